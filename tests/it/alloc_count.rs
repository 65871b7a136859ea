//! The counting allocator that the no-allocation tests rely on must itself
//! count: a test of the test tool.

use phonotaxis::rt::alloc_count::count_allocations;

#[test]
fn counts_heap_allocations_of_this_thread_only() {
    let (v, n) = count_allocations(|| vec![1u8; 64]);
    assert_eq!(n, 1);
    drop(v);
    let (_, n) = count_allocations(|| {
        let mut s = 0u64;
        for i in 0..1000u64 {
            s = s.wrapping_add(i * i);
        }
        std::hint::black_box(s)
    });
    assert_eq!(n, 0);
    // Another thread's allocations are not ours.
    let h = std::thread::spawn(|| vec![0u32; 1000]);
    let (_, n) = count_allocations(|| std::thread::sleep(std::time::Duration::from_millis(5)));
    assert_eq!(n, 0);
    drop(h.join().unwrap());
}
