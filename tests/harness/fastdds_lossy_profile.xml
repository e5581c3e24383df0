<?xml version="1.0" encoding="UTF-8"?>
<!--
  tests/harness/fastdds_profile.xml with a 32 KiB UDP receive buffer (and messages of at
  most 8 KiB, which Fast DDS requires to fit in it), for the harness process of
  tests/harness/lossy_flood.py only: its readers lose datagrams under a command flood,
  which a reader with the default buffer does only now and then.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>legdh_udp_loopback</transport_id>
        <type>UDPv4</type>
        <!-- A small socket buffer: under a command flood the reader loses datagrams and
             needs repairs (the wedge in tests/harness/test_node_flood_wedge.py). -->
        <receiveBufferSize>32768</receiveBufferSize>
        <maxMessageSize>8192</maxMessageSize>
        <interfaces>
          <allowlist>
            <interface name="lo"/>
          </allowlist>
        </interfaces>
      </transport_descriptor>
    </transport_descriptors>

    <participant profile_name="legdh_participant" is_default_profile="true">
      <rtps>
        <userTransports>
          <transport_id>legdh_udp_loopback</transport_id>
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
      </rtps>
    </participant>

    <data_writer profile_name="legdh_writer" is_default_profile="true">
      <times>
        <heartbeat_period>
          <sec>0</sec>
          <nanosec>50000000</nanosec>
        </heartbeat_period>
      </times>
    </data_writer>
  </profiles>
</dds>
