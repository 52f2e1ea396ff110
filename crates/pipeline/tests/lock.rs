//! The store lock: who holds it, and when it is taken over.

use pipeline::cache::{Cache, Lock, LockError, hostname};

fn store(name: &str) -> (std::path::PathBuf, Cache) {
    let d = std::env::temp_dir().join(format!("repro-lock-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let c = Cache::open(&d).unwrap();
    (d, c)
}

#[test]
fn a_free_store_is_locked_and_released() {
    let (d, c) = store("free");
    let l = Lock::acquire(&c).unwrap();
    assert!(l.notice.is_none());
    let text = std::fs::read_to_string(c.dir.join("lock")).unwrap();
    assert_eq!(
        text.trim(),
        format!("{} {}", std::process::id(), hostname())
    );
    drop(l);
    assert!(!c.dir.join("lock").exists());
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_live_holder_on_this_host_is_named() {
    let (d, c) = store("live");
    // this very process is alive
    std::fs::write(
        c.dir.join("lock"),
        format!("{} {}\n", std::process::id(), hostname()),
    )
    .unwrap();
    match Lock::acquire(&c) {
        Err(e @ LockError::Held { .. }) => {
            assert!(
                e.to_string().contains(&std::process::id().to_string()),
                "{e}"
            )
        }
        other => panic!("{:?}", other.map(|_| ())),
    }
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn another_hosts_lock_names_the_host_and_the_file() {
    let (d, c) = store("other");
    std::fs::write(c.dir.join("lock"), "4242 node17.cluster\n").unwrap();
    let e = Lock::acquire(&c).map(|_| ()).unwrap_err();
    let msg = e.to_string();
    assert!(matches!(e, LockError::OtherHost { .. }), "{msg}");
    assert!(
        msg.contains("node17.cluster") && msg.contains("remove") && msg.contains("lock"),
        "{msg}"
    );
    assert!(c.dir.join("lock").exists(), "not taken over");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn dead_empty_or_garbage_locks_are_taken_over_with_a_notice() {
    // a pid that cannot be running: above the kernel's pid_max
    for (name, text) in [
        ("dead", format!("4194305 {}\n", hostname())),
        ("empty", String::new()),
        ("garbage", "\u{0}\u{1}not a lock".to_string()),
    ] {
        let (d, c) = store(name);
        std::fs::write(c.dir.join("lock"), text).unwrap();
        let l = Lock::acquire(&c).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert!(
            l.notice.as_deref().is_some_and(|n| n.contains("took over")),
            "{name}"
        );
        let now = std::fs::read_to_string(c.dir.join("lock")).unwrap();
        assert!(
            now.starts_with(&std::process::id().to_string()),
            "{name}: {now}"
        );
        drop(l);
        let _ = std::fs::remove_dir_all(&d);
    }
}

#[test]
fn a_directory_in_place_of_the_lock_is_diagnosed() {
    let (d, c) = store("dir");
    std::fs::create_dir_all(c.dir.join("lock")).unwrap();
    let e = Lock::acquire(&c).map(|_| ()).unwrap_err();
    assert!(e.to_string().contains("is a directory"), "{e}");
    let _ = std::fs::remove_dir_all(&d);
}
