<?xml version="1.0" encoding="UTF-8"?>
<!--
  Fast DDS profile for leg_dh's rclpy tests and tools (FASTDDS_DEFAULT_PROFILES_FILE, set by
  launch_scripts/env.sh). Checked against Fast DDS 3.2 (the ros-kilted-* wheels).

  - Transport: UDPv4 on the loopback interface only, builtin transports (SHM + UDP on every
    interface) off. Processes still run inside launch_scripts/netns.sh; this keeps a process
    started outside one from announcing itself on the machine's network. Plain UDP, no SHM,
    also matches what RustDDS speaks, and leaves nothing in /dev/shm after a killed process.
  - Writers heartbeat every 50 ms (default 3 s), so a sample sent just after discovery, that
    the reader dropped because it had not yet matched the writer, is repaired within ~50 ms.
-->
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>legdh_udp_loopback</transport_id>
        <type>UDPv4</type>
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
