//! Length fields are checked against the bytes there are, not trusted to size an
//! allocation: a message claiming 2^31 elements or a 2^31-byte string is refused after
//! allocating no more than the payload itself could fill. The allocator here records
//! the largest single request.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use leg_dh::msgs::{from_cdr, to_cdr, JointState, LegJointAngles};

struct Largest;

thread_local! {
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Largest {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = LARGEST.try_with(|c| c.set(c.get().max(layout.size())));
        unsafe { System.alloc(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = LARGEST.try_with(|c| c.set(c.get().max(new_size)));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Largest = Largest;

/// The largest allocation `f` makes (this thread).
fn largest_during<R>(f: impl FnOnce() -> R) -> (R, usize) {
    LARGEST.with(|c| c.set(0));
    let r = f();
    (r, LARGEST.with(|c| c.get()))
}

const HUGE: u32 = 1 << 31;

/// A JointState with an empty header, then `name` claiming `names` strings and the
/// 16 bytes that follow.
fn joint_state(names: u32, tail: &[u8]) -> Vec<u8> {
    let mut b = to_cdr(&JointState::default()).unwrap();
    // Encapsulation; stamp (8), frame_id "" (length 1, its NUL), padding to 16.
    b.truncate(4 + 16);
    b.extend(names.to_le_bytes());
    b.extend(tail);
    b
}

#[test]
fn a_sequence_claiming_2_pow_31_elements_is_refused_by_size() {
    for bytes in [
        // 2^31 names, then what would be one more.
        joint_state(HUGE, &[2, 0, 0, 0, b'a', 0, 0, 0]),
        // No names, 2^31 positions (doubles: 16 GiB if allocated from the length).
        joint_state(0, &[0, 0, 0, 0x80, 0, 0, 0, 0, 0, 0, 0, 0]),
    ] {
        let (r, largest) = largest_during(|| from_cdr::<JointState>(&bytes));
        let e = r.unwrap_err();
        assert!(e.to_string().contains("do not decode"), "{e}");
        // Error text and a few small vectors: far below the claimed size.
        assert!(
            largest < 4096,
            "{largest} bytes allocated for {} bytes",
            bytes.len()
        );
    }
}

#[test]
fn a_string_claiming_2_pow_31_bytes_is_refused_by_size() {
    let mut b = to_cdr(&LegJointAngles::default()).unwrap();
    // The procedure's length field is the last 4-byte word before its NUL.
    let n = b.len();
    assert_eq!(&b[n - 5..], &[1, 0, 0, 0, 0]);
    b[n - 5..n - 1].copy_from_slice(&HUGE.to_le_bytes());
    let (r, largest) = largest_during(|| from_cdr::<LegJointAngles>(&b));
    assert!(r.is_err());
    assert!(largest < 4096, "{largest} bytes allocated");
}
