//! One CatEnv step (and a reset) allocates nothing on the heap: counted by a
//! global allocator wrapper.

use cat_env::ACT_DIM;
use cat_env::{ActionMode, CatEnv, EnvConfig, Randomization};
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;
static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Count only on the thread under test (the test harness allocates on its own).
    static ARMED: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn count() {
    if ARMED.with(|a| a.get()) {
        ALLOCATIONS.fetch_add(1, Ordering::SeqCst);
    }
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_and_resetting_allocate_nothing() {
    let cfg = EnvConfig {
        action_mode: ActionMode::Normalized,
        randomization: Randomization::ROBUST,
        ..EnvConfig::default()
    };
    let mut env = CatEnv::new(cfg).unwrap();
    env.reset(Some(1)).unwrap();
    let actions: Vec<[f32; ACT_DIM]> = (0..64)
        .map(|k| std::array::from_fn(|j| (((k * 7 + j * 3) % 11) as f32 / 5.0) - 1.0))
        .collect();
    let before = ALLOCATIONS.load(Ordering::SeqCst);
    ARMED.with(|a| a.set(true));
    let mut episodes = 0;
    for k in 0..2000 {
        let s = env.step(&actions[k % actions.len()]).unwrap();
        if s.terminated || s.truncated {
            episodes += 1;
            env.reset(None).unwrap();
        }
    }
    ARMED.with(|a| a.set(false));
    let after = ALLOCATIONS.load(Ordering::SeqCst);
    assert!(episodes > 10, "{episodes}");
    assert_eq!(after - before, 0, "heap allocations during 2000 steps");
}
