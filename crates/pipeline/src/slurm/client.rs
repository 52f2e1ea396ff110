//! Slurm's own client commands (`sbatch`, `squeue`, `sacct`, `scancel`),
//! called in batches and counted: one `squeue` for every job the head
//! watches, one `sacct` for every job that has left the queue.

use std::process::Command;
use std::sync::atomic::{AtomicU64, Ordering};

#[derive(Debug, thiserror::Error)]
pub enum SlurmError {
    #[error(
        "`{command}` not found on PATH: --executor slurm needs Slurm's client commands (sbatch, squeue, sacct, scancel) of a running cluster"
    )]
    NotFound { command: String },
    #[error("`{command}` failed ({status}): {stderr}")]
    Failed {
        command: String,
        status: String,
        stderr: String,
    },
    #[error("`{command}` printed {output:?}, not a job id")]
    Unparsed { command: String, output: String },
}

/// How many of each command the head issued.
#[derive(Debug, Default)]
pub struct Counts {
    pub sbatch: AtomicU64,
    pub squeue: AtomicU64,
    pub sacct: AtomicU64,
    pub scancel: AtomicU64,
}

impl Counts {
    pub fn total(&self) -> u64 {
        [&self.sbatch, &self.squeue, &self.sacct, &self.scancel]
            .iter()
            .map(|c| c.load(Ordering::Relaxed))
            .sum()
    }
    pub fn line(&self) -> String {
        format!(
            "sbatch {}, squeue {}, sacct {}, scancel {}",
            self.sbatch.load(Ordering::Relaxed),
            self.squeue.load(Ordering::Relaxed),
            self.sacct.load(Ordering::Relaxed),
            self.scancel.load(Ordering::Relaxed)
        )
    }
}

/// One job (or array element) as Slurm reports it.
#[derive(Clone, Debug, PartialEq)]
pub struct JobInfo {
    /// `12` or, for an array element, `12_3`.
    pub id: String,
    /// The element's own job id once it has started (`15` for `12_3`).
    pub raw: Option<String>,
    /// `PENDING`, `RUNNING`, `COMPLETED`, `FAILED`, `CANCELLED`, `TIMEOUT`,
    /// `OUT_OF_MEMORY`, ...
    pub state: String,
    pub reason: String,
    /// `code:signal`, as sacct writes it.
    pub exit: Option<String>,
    pub node: String,
    pub name: String,
}

/// States after which a job does nothing more.
pub fn is_final(state: &str) -> bool {
    matches!(
        state,
        "COMPLETED"
            | "FAILED"
            | "CANCELLED"
            | "TIMEOUT"
            | "OUT_OF_MEMORY"
            | "NODE_FAIL"
            | "BOOT_FAIL"
            | "DEADLINE"
            | "PREEMPTED"
            | "SPECIAL_EXIT"
            | "REVOKED"
            // ours: gone from the queue with no record and no accounting entry
            | "LOST"
    )
}

/// A job to submit: an array of `count` elements running `script`.
pub struct Submission<'a> {
    pub name: &'a str,
    pub script: &'a std::path::Path,
    pub count: usize,
    pub throttle: u64,
    pub chdir: &'a std::path::Path,
    /// `--output` pattern (`%A_%a`).
    pub log: &'a std::path::Path,
    pub cpus: u64,
    pub mem: Option<&'a str>,
    pub time: Option<&'a str>,
    pub partition: Option<&'a str>,
    pub account: Option<&'a str>,
    pub qos: Option<&'a str>,
    pub extra: &'a [String],
}

impl Submission<'_> {
    /// The sbatch arguments, in a fixed order.
    pub fn args(&self) -> Vec<String> {
        let mut a = vec![
            "--parsable".to_string(),
            format!("--job-name={}", self.name),
            format!(
                "--array=0-{}%{}",
                self.count.saturating_sub(1),
                self.throttle
            ),
            format!("--chdir={}", self.chdir.display()),
            format!("--output={}", self.log.display()),
            format!("--cpus-per-task={}", self.cpus),
            "--ntasks=1".to_string(),
            "--nodes=1".to_string(),
        ];
        let opt = |a: &mut Vec<String>, flag: &str, v: Option<&str>| {
            if let Some(v) = v {
                a.push(format!("--{flag}={v}"));
            }
        };
        opt(&mut a, "mem", self.mem);
        opt(&mut a, "time", self.time);
        opt(&mut a, "partition", self.partition);
        opt(&mut a, "account", self.account);
        opt(&mut a, "qos", self.qos);
        a.extend(self.extra.iter().cloned());
        a.push(self.script.display().to_string());
        a
    }
}

/// The cluster, through its client commands on PATH.
#[derive(Default)]
pub struct SlurmCli {
    pub counts: Counts,
}

fn run(command: &str, args: &[String]) -> Result<(bool, String, String), SlurmError> {
    let out = Command::new(command).args(args).output().map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            SlurmError::NotFound {
                command: command.into(),
            }
        } else {
            SlurmError::Failed {
                command: command.into(),
                status: e.to_string(),
                stderr: String::new(),
            }
        }
    })?;
    Ok((
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).trim().to_string(),
    ))
}

fn failed(command: &str, stderr: String) -> SlurmError {
    SlurmError::Failed {
        command: command.into(),
        status: "non-zero exit".into(),
        stderr,
    }
}

/// `squeue -O` fields, `|`-separated.
const SQUEUE_FORMAT: &str = "JobArrayID:|,JobID:|,State:|,Reason:|,exit_code:|,NodeList:|,Name:";

/// Parse `squeue -r -O SQUEUE_FORMAT` lines. A pending element's JobID is
/// its array's id, so the raw id is kept only once the element has started.
pub fn parse_squeue(text: &str) -> Vec<JobInfo> {
    text.lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.splitn(7, '|').map(str::trim).collect();
            if f.len() < 7 || f[0].is_empty() {
                return None;
            }
            let state = f[2].to_string();
            // squeue's exit_code is the wait status: code × 256 + signal
            let exit = f[4]
                .parse::<u32>()
                .ok()
                .map(|w| format!("{}:{}", w >> 8, w & 0x7f));
            Some(JobInfo {
                id: f[0].to_string(),
                raw: (state != "PENDING" && f[1] != f[0]).then(|| f[1].to_string()),
                state,
                reason: f[3].to_string(),
                exit,
                node: f[5].to_string(),
                name: f[6].to_string(),
            })
        })
        .collect()
}

/// Parse `sacct -P -n -o JobID,State,ExitCode,NodeList,JobName` lines
/// (`CANCELLED by 0` is CANCELLED).
pub fn parse_sacct(text: &str) -> Vec<JobInfo> {
    text.lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split('|').collect();
            if f.len() < 5 || f[0].is_empty() || f[0].contains('.') {
                return None;
            }
            Some(JobInfo {
                id: f[0].to_string(),
                raw: None,
                state: f[1].split_whitespace().next().unwrap_or("").to_string(),
                reason: String::new(),
                exit: Some(f[2].to_string()),
                node: f[3].to_string(),
                name: f[4].to_string(),
            })
        })
        .collect()
}

impl SlurmCli {
    /// Submit; returns the job id.
    pub fn submit(&self, s: &Submission) -> Result<String, SlurmError> {
        self.counts.sbatch.fetch_add(1, Ordering::Relaxed);
        let (ok, out, err) = run("sbatch", &s.args())?;
        if !ok {
            return Err(failed("sbatch", err));
        }
        // --parsable: `id` or `id;cluster`
        let id = out.trim().split(';').next().unwrap_or("").to_string();
        if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
            return Err(SlurmError::Unparsed {
                command: "sbatch".into(),
                output: out,
            });
        }
        Ok(id)
    }

    /// What squeue knows (pending, running and recently finished, one line
    /// per array element) about the jobs `ids` (array ids or plain ids), in
    /// one call.
    pub fn query(&self, ids: &[String]) -> Result<Vec<JobInfo>, SlurmError> {
        if ids.is_empty() {
            return Ok(vec![]);
        }
        self.squeue(&["-j".to_string(), ids.join(",")])
    }

    /// Jobs by name (to find a submission whose id the head did not get to
    /// write down before it died).
    pub fn query_names(&self, names: &[String]) -> Result<Vec<JobInfo>, SlurmError> {
        if names.is_empty() {
            return Ok(vec![]);
        }
        self.squeue(&["-n".to_string(), names.join(",")])
    }

    fn squeue(&self, filter: &[String]) -> Result<Vec<JobInfo>, SlurmError> {
        self.counts.squeue.fetch_add(1, Ordering::Relaxed);
        let mut args: Vec<String> = ["-h", "-r", "-t", "all", "-O", SQUEUE_FORMAT]
            .iter()
            .map(|s| s.to_string())
            .collect();
        args.extend_from_slice(filter);
        let (ok, out, err) = run("squeue", &args)?;
        if !ok {
            // every id already purged from the controller
            if err.contains("Invalid job id") {
                return Ok(vec![]);
            }
            return Err(failed("squeue", err));
        }
        Ok(parse_squeue(&out))
    }

    /// Final states of jobs that have left squeue, from accounting: `sacct`
    /// (ids as `12_3`), else, where accounting storage is off, `sacct -c`
    /// (the job-completion log, which knows elements by their raw ids:
    /// `raw` maps raw id → element id). One call each.
    pub fn accounting(
        &self,
        ids: &[String],
        raw: &[(String, String)],
    ) -> Result<Vec<JobInfo>, SlurmError> {
        if ids.is_empty() {
            return Ok(vec![]);
        }
        self.counts.sacct.fetch_add(1, Ordering::Relaxed);
        let fields = "JobID,State,ExitCode,NodeList,JobName";
        let args = |extra: &[&str], list: String| -> Vec<String> {
            let mut a: Vec<String> = extra.iter().map(|s| s.to_string()).collect();
            a.extend(["-P", "-n", "-o", fields, "-j"].map(String::from));
            a.push(list);
            a
        };
        let (ok, out, err) = run("sacct", &args(&["-X"], ids.join(",")))?;
        if ok && !out.trim().is_empty() {
            return Ok(parse_sacct(&out));
        }
        let disabled = err.contains("accounting storage is disabled")
            || out.contains("accounting storage is disabled");
        if (!ok || disabled) && !raw.is_empty() {
            self.counts.sacct.fetch_add(1, Ordering::Relaxed);
            let list = raw
                .iter()
                .map(|(r, _)| r.as_str())
                .collect::<Vec<_>>()
                .join(",");
            let (ok, out, err) = run("sacct", &args(&["-c"], list))?;
            if !ok {
                return Err(failed("sacct -c", err));
            }
            return Ok(parse_sacct(&out)
                .into_iter()
                .filter_map(|mut j| {
                    let (_, id) = raw.iter().find(|(r, _)| *r == j.id)?;
                    j.raw = Some(j.id.clone());
                    j.id = id.clone();
                    Some(j)
                })
                .collect());
        }
        if ok || disabled {
            Ok(vec![])
        } else {
            Err(failed("sacct", err))
        }
    }

    /// Cancel jobs (array ids cancel every element), in one call; with
    /// `pending_only`, only those that have not started.
    pub fn cancel(&self, ids: &[String], pending_only: bool) -> Result<(), SlurmError> {
        if ids.is_empty() {
            return Ok(());
        }
        self.counts.scancel.fetch_add(1, Ordering::Relaxed);
        let mut args = vec![];
        if pending_only {
            args.push("--state=PENDING".to_string());
        }
        args.extend_from_slice(ids);
        let (ok, _, err) = run("scancel", &args)?;
        if ok {
            Ok(())
        } else {
            Err(failed("scancel", err))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn squeue_lines() {
        // as Slurm 22.05 prints them (seen on the CI cluster)
        let text = "3_1|5|COMPLETED|None|0|n1|repro-x\n3_2|3|PENDING|JobArrayTaskLimit|0||repro-x\n2|2|FAILED|NonZeroExitCode|768|n1|t.fail\n\n";
        let j = parse_squeue(text);
        assert_eq!(j.len(), 3);
        assert_eq!(j[0].raw.as_deref(), Some("5"));
        assert_eq!(j[0].exit.as_deref(), Some("0:0"));
        assert_eq!(j[1].raw, None);
        assert_eq!(j[1].state, "PENDING");
        assert_eq!(j[2].exit.as_deref(), Some("3:0"));
        assert_eq!(j[2].raw, None, "a plain job's raw id is its id");
    }

    #[test]
    fn sacct_lines() {
        let text = "4_0|COMPLETED|0:0|n2|arr\n8|CANCELLED by 0|0:15|n1|x\n8.batch|CANCELLED|0:15|n1|batch\n";
        let j = parse_sacct(text);
        assert_eq!(j.len(), 2);
        assert_eq!(j[1].state, "CANCELLED");
        assert_eq!(j[1].exit.as_deref(), Some("0:15"));
    }

    #[test]
    fn sbatch_arguments() {
        let extra = vec!["--constraint=x".to_string()];
        let s = Submission {
            name: "repro-1",
            script: std::path::Path::new("/s/b.sh"),
            count: 5,
            throttle: 2,
            chdir: std::path::Path::new("/w"),
            log: std::path::Path::new("/w/.repro/slurm/logs/%A_%a.log"),
            cpus: 2,
            mem: Some("4G"),
            time: Some("10:00"),
            partition: Some("debug"),
            account: None,
            qos: None,
            extra: &extra,
        };
        let a = s.args();
        assert!(a.contains(&"--array=0-4%2".to_string()));
        assert!(a.contains(&"--mem=4G".to_string()));
        assert!(a.contains(&"--partition=debug".to_string()));
        assert!(!a.iter().any(|x| x.starts_with("--account")));
        assert_eq!(a.last().unwrap(), "/s/b.sh");
        assert_eq!(a[a.len() - 2], "--constraint=x");
    }
}
