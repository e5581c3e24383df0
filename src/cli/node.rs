//! `leg_dh node --ros-args ...`: runs the ROS 2 node until SIGINT/SIGTERM.

use anyhow::Context;

/// Runs the node with its command-line `args` (`--ros-args ...`) until it is stopped.
pub fn run(args: &[String]) -> anyhow::Result<()> {
    large_buffers_mapped();
    crate::node::run(args).context("leg_dh node")
}

/// Allocations of 256 KiB and more (a client's 1 MB request as DDS reassembles and the
/// node decodes it) get pages of their own, which go back to the system when freed.
/// glibc's default raises its mmap threshold to the largest block freed so far and serves
/// later ones from its heaps, which then grew by about 2 MiB over the first 60 such
/// requests before levelling off (tests/harness/test_node_client_memory.py); an idle node
/// also kept 10 MiB more resident. The node allocates nothing that large per message.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn large_buffers_mapped() {
    const M_MMAP_THRESHOLD: i32 = -3;
    extern "C" {
        fn mallopt(param: i32, value: i32) -> i32;
    }
    // SAFETY: mallopt(3) only sets a glibc malloc parameter; it is called here, before
    // the node starts any thread.
    if unsafe { mallopt(M_MMAP_THRESHOLD, 256 * 1024) } != 1 {
        tracing::debug!("mallopt(M_MMAP_THRESHOLD) refused; glibc's default stays");
    }
}

#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn large_buffers_mapped() {}
