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

#[test]
fn taking_the_lock_sweeps_what_killed_writes_left() {
    let (d, c) = store("sweep");
    let host = hostname();
    // no process has this pid (above the kernel's pid_max)
    let dead = u32::MAX;
    let live = std::process::id();
    let files = [
        // a record's write killed before its rename, by a dead process
        ("tasks", format!(".abc.json.{host}.{dead}.0.tmp"), false),
        ("last", format!(".d3f.json.{host}.{dead}.17.tmp"), false),
        ("index", format!(".records.{host}.{dead}.2.tmp"), false),
        // a write under way in a live process of this host
        ("tasks", format!(".abd.json.{host}.{live}.3.tmp"), true),
        // another host's: nothing says whether its process runs
        ("tasks", format!(".abe.json.elsewhere.{dead}.0.tmp"), true),
        // records themselves, and names of another shape
        ("tasks", "abc.json".to_string(), true),
        ("tasks", format!(".abf.json.{host}.{dead}.x.tmp"), true),
        ("tasks", format!("abg.json.{host}.{dead}.0.tmp"), true),
    ];
    for (sub, name, _) in &files {
        std::fs::create_dir_all(c.dir.join(sub)).unwrap();
        std::fs::write(c.dir.join(sub).join(name), b"").unwrap();
    }
    let l = Lock::acquire(&c).unwrap();
    for (sub, name, kept) in &files {
        assert_eq!(c.dir.join(sub).join(name).exists(), *kept, "{sub}/{name}");
    }
    drop(l);
    let _ = std::fs::remove_dir_all(&d);
}
