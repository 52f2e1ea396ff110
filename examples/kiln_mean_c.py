"""Redraw the kiln report's Fig. 5 (mean axial position <c> of the red
particles vs revolutions n, 3D) from the published Parquet results, in pandas
and matplotlib, with the provenance of the tables in the title.

    python3 examples/kiln_mean_c.py [RESULTS_DIR] [--experiment kiln] [--out fig5.png]

RESULTS_DIR defaults to ./results (what `repro run pipeline.yaml` publishes).
Needs pandas, pyarrow and matplotlib (pip install pandas pyarrow matplotlib).
"""
import argparse
import json
import pathlib
import sys

import matplotlib

matplotlib.use("Agg")  # files only: no display needed
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402


def load(results: pathlib.Path, experiment: str, table: str):
    """A published table and its provenance (the `.provenance.json` beside it)."""
    path = results / experiment / f"{table}.parquet"
    frame = pd.read_parquet(path)
    provenance = json.loads(path.with_name(path.name + ".provenance.json").read_text())
    return frame, provenance


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="?", default="results", type=pathlib.Path)
    ap.add_argument("--experiment", default="kiln")
    ap.add_argument("--out", default="kiln_fig5_mean_c.png", type=pathlib.Path)
    a = ap.parse_args()

    series, prov = load(a.results, a.experiment, "series")
    summary, _ = load(a.results, a.experiment, "summary")
    # join the per-run summary (D/R², the regime) onto the per-revolution series
    runs = series[series.dim == 3].merge(
        summary[["task", "D_over_R2", "regime"]], on="task", how="left"
    )
    if runs.empty:
        print(f"no 3D runs in {a.results / a.experiment}", file=sys.stderr)
        return 1

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for (task, fr, j), run in runs.groupby(["task", "Fr", "J"], sort=True):
        run = run.sort_values("n")
        label = f"Fr = {fr:g}, J = {100 * j:.0f} %, D/R² = {run.D_over_R2.iloc[0]:.2e}"
        ax.plot(run.n, run.mean_c, marker="o", markersize=2, label=label)
    ax.set_xlabel("revolutions n")
    ax.set_ylabel("⟨c⟩ (axial position of the red particles / L)")
    commit = prov.get("provenance", {}).get("git_commit") or "unknown"
    rustc = prov.get("linked", {}).get("rustc", "")
    ax.set_title(
        f"Fig. 5, {a.experiment} ({prov['profile']} profile)\n"
        f"commit {commit[:12]}, code {prov['code_fingerprint'][:12]} {rustc}".strip(),
        fontsize=8,
    )
    ax.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(a.out, dpi=120)
    print(f"wrote {a.out}: {runs.task.nunique()} runs, {len(runs)} points, profile {prov['profile']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
