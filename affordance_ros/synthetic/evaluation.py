"""
The synthetic evaluation of Sec. VI-A (Fig. 9).

Ground-truth affordances G: domain -> {0, 1} are intersections of random
half-planes. Observations are drawn at uniformly random reference points,
labelled by G (a+ where G = 1, a- where G = 0, with masses (1, 0) and (0, 1)
before generalization), spread by the kernel of Eq. 8 with certainty eta and
fused one by one with Dempster's rule into a joint belief that starts
vacuous. After every observation the decision v > 0.5 (Eq. 9) is scored
against G on a dense evaluation grid (F1), and the mean uncertainty m(X) and
mean conflict m(a+) m(a-) over the grid are recorded.

Two separate two-dimensional domains, as in the paper:

* positions: (x, y) in [-10, 10]^2 at a fixed orientation; only the
  Gaussian position kernel (sigma_pos) varies;
* orientations: (roll, pitch) in [-pi/2, pi/2]^2, the rotation
  Rz(0) Ry(pitch) Rx(roll), at a fixed position; only the quaternion vMF
  kernel (sigma_rot) varies. Half-planes are drawn in (roll, pitch)
  coordinates. The range stays inside +-90 deg so that the chart has no
  wrap-around or gimbal lock; rotation distances are still measured on
  the quaternions by the kernel, not in the chart.

All ground truths are processed at once as (truths x grid) arrays.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from ..core import quaternion as quat
from ..core.belief import Masses, conflict, decision, vacuous
from ..core.fusion import dempster
from ..core.generalization import orientation_kernel, position_kernel
from ..paths import config_path, load_yaml


@dataclass
class Config:
    n_truths: int = 400
    n_observations: int = 100
    sigma_pos: float = 0.6
    sigma_rot: float = np.pi / 8
    eta: float = 0.6
    seed: int = 0
    grid_size: int = 100
    min_halfspaces: int = 1
    max_halfspaces: int = 4
    min_positive_fraction: float = 0.05
    position_extent: float = 10.0
    orientation_extent: float = np.pi / 2
    kernel_cutoff: float = 0.0
    report_at: list = field(default_factory=lambda: [1, 2, 5, 10, 25, 50, 100])
    output_dir: str = "results/synthetic"

    @classmethod
    def from_yaml(cls, path) -> "Config":
        data = load_yaml(path)
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"{path}: unknown keys {unknown}")
        return cls(**data)


@dataclass
class Domain:
    """
    A 2D domain: a chart and how chart points become poses.

    Chart coordinates are in [-extent, extent]^2.
    """

    name: str
    extent: float

    def poses(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Positions (..., 1, 3) and quaternions (..., 1, 4) of chart points (..., 2)."""
        shape = xy.shape[:-1]
        if self.name == "positions":
            pos = np.concatenate([xy, np.zeros(shape + (1,))], axis=-1)
            q = np.broadcast_to(np.array([0.0, 0.0, 0.0, 1.0]), shape + (4,))
        else:
            pos = np.zeros(shape + (3,))
            q = quat.from_euler_xyz(xy[..., 0], xy[..., 1], np.zeros(shape))
        return pos[..., None, :], q[..., None, :]


def evaluation_grid(extent: float, n: int) -> np.ndarray:
    """Cell centres of an n x n grid over [-extent, extent]^2, shape (n * n, 2), row-major in y."""
    c = (np.arange(n) + 0.5) / n * 2 * extent - extent
    xx, yy = np.meshgrid(c, c, indexing="xy")
    return np.stack([xx.ravel(), yy.ravel()], axis=-1)


def sample_halfspaces(rng: np.random.Generator, cfg: Config, extent: float, grid: np.ndarray):
    """Draw one ground truth: (points (H, 2), normals (H, 2)) with G(x) = all(n . (x - p) <= 0)."""
    while True:
        h = int(rng.integers(cfg.min_halfspaces, cfg.max_halfspaces + 1))
        points = rng.uniform(-0.8 * extent, 0.8 * extent, size=(h, 2))
        angle = rng.uniform(0, 2 * np.pi, size=h)
        normals = np.stack([np.cos(angle), np.sin(angle)], axis=-1)
        frac = truth(points, normals, grid).mean()
        if cfg.min_positive_fraction <= frac <= 1.0 - cfg.min_positive_fraction:
            return points, normals


def truth(points: np.ndarray, normals: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """G(xy) for one ground truth; xy (..., 2)."""
    side = np.einsum("...k,hk->...h", xy, normals) - np.sum(points * normals, axis=-1)
    return np.all(side <= 0.0, axis=-1)


def f1_scores(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """F1 per row of boolean arrays (T, M); F1 = 0 where there are no true positives."""
    tp = np.count_nonzero(pred & gt, axis=1)
    fp = np.count_nonzero(pred & ~gt, axis=1)
    fn = np.count_nonzero(~pred & gt, axis=1)
    denom = 2 * tp + fp + fn
    return np.where(denom > 0, 2 * tp / np.maximum(denom, 1), 0.0)


def run_domain(domain: Domain, cfg: Config, rng: np.random.Generator, progress=None) -> dict:
    """Fuse cfg.n_observations observations into cfg.n_truths beliefs; returns per-step metrics."""
    grid_xy = evaluation_grid(domain.extent, cfg.grid_size)
    grid_pos, grid_q = domain.poses(grid_xy)  # (M, 1, 3), (M, 1, 4)
    truths = [sample_halfspaces(rng, cfg, domain.extent, grid_xy) for _ in range(cfg.n_truths)]
    gt = np.stack([truth(p, n, grid_xy) for p, n in truths])  # (T, M)
    t, m = gt.shape
    joint: Masses = vacuous((t, m))
    steps = cfg.n_observations
    out = {k: np.zeros((steps, t)) for k in ("f1", "uncertainty", "conflict", "K")}
    example = {"observations": [], "outcomes": [], "snapshots": {}}
    for step in range(steps):
        ref_xy = rng.uniform(-domain.extent, domain.extent, size=(t, 2))
        label = np.array([truth(p, n, ref_xy[i]) for i, (p, n) in enumerate(truths)])
        ref_pos, ref_q = domain.poses(ref_xy)  # (T, 1, 3), (T, 1, 4)
        if domain.name == "positions":
            delta = position_kernel(
                ref_pos[:, None], grid_pos[None], cfg.sigma_pos, cfg.kernel_cutoff
            )
        else:
            delta = orientation_kernel(ref_q[:, None], grid_q[None], cfg.sigma_rot)
        scale = cfg.eta * delta  # (T, M)
        ob = np.where(label[:, None], scale, 0.0)
        od = np.where(label[:, None], 0.0, scale)
        joint, k = dempster(joint, Masses(ob, od, 1.0 - ob - od))
        pred = decision(joint) > 0.5
        out["f1"][step] = f1_scores(pred, gt)
        out["uncertainty"][step] = joint.uncertainty.mean(axis=1)
        out["conflict"][step] = conflict(joint).mean(axis=1)
        out["K"][step] = k.mean(axis=1)
        example["observations"].append(ref_xy[0])
        example["outcomes"].append(bool(label[0]))
        if step + 1 in (1, 2, 4, 8, steps):
            example["snapshots"][step + 1] = Masses(*(x[0].copy() for x in joint))
        if progress is not None:
            progress.update(1)
    example["truth"] = gt[0]
    return {"metrics": out, "example": example, "grid_xy": grid_xy}


def summarize(metrics: dict) -> dict:
    return {k: (v.mean(axis=1), v.std(axis=1)) for k, v in metrics.items()}


def write_csv(path: Path, results: dict) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow([
            "domain",
            "observations",
            "f1_mean",
            "f1_std",
            "uncertainty_mean",
            "uncertainty_std",
            "conflict_mean",
            "conflict_std",
            "conflict_factor_K_mean",
        ])
        for name, res in results.items():
            s = summarize(res["metrics"])
            for i in range(len(s["f1"][0])):
                w.writerow(
                    [name, i + 1]
                    + [
                        f"{s[k][j][i]:.6f}"
                        for k in ("f1", "uncertainty", "conflict")
                        for j in (0, 1)
                    ]
                    + [f"{s['K'][0][i]:.6f}"]
                )


def plot_fig9(path: Path, results: dict, cfg: Config) -> None:
    from ..core.render import _pyplot

    plt = _pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    titles = {
        "f1": "F1 of v > 0.5",
        "uncertainty": "mean uncertainty m(X)",
        "conflict": "mean conflict m(a+) m(a-)",
    }
    for ax, key in zip(axes, ("f1", "uncertainty", "conflict")):
        for name, res in results.items():
            mean, std = summarize(res["metrics"])[key]
            x = np.arange(1, len(mean) + 1)
            ax.plot(x, mean, label=name)
            ax.fill_between(x, mean - std, mean + std, alpha=0.2)
        ax.set_title(titles[key])
        ax.set_xlabel("fused observations")
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.suptitle(
        f"Synthetic evaluation (Sec. VI-A): {cfg.n_truths} ground truths,"
        f" sigma_pos={cfg.sigma_pos:g}, sigma_rot={cfg.sigma_rot:.4g}, eta={cfg.eta:g},"
        f" cutoff={cfg.kernel_cutoff:g}",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_example(path: Path, results: dict, cfg: Config) -> None:
    """
    Plot Fig. 7-style panels of the first ground truth of each domain.

    After 1, 2, 4 and 8 observations.
    """
    from ..core.render import render_slices

    panels = []
    for name, res in results.items():
        ex = res["example"]
        ext = cfg.position_extent if name == "positions" else cfg.orientation_extent
        n = cfg.grid_size
        gt = ex["truth"].astype(float)
        panels.append({
            "masses": Masses(gt.reshape(n, n), (1 - gt).reshape(n, n), np.zeros((n, n))),
            "extent": (-ext, ext, -ext, ext),
            "title": f"{name}: ground truth",
        })
        for count, snap in ex["snapshots"].items():
            if count > 8:
                continue
            panels.append({
                "masses": Masses(*(x.reshape(n, n) for x in snap)),
                "extent": (-ext, ext, -ext, ext),
                "observations": (
                    np.array(ex["observations"][:count]),
                    np.array(ex["outcomes"][:count]),
                ),
                "title": f"{name}: {count} observation(s)",
                "labels": ("x", "y") if name == "positions" else ("roll [rad]", "pitch [rad]"),
            })
    render_slices(path, panels, ncols=5)


def markdown_table(results: dict, report_at) -> str:
    lines = [
        (
            "| observations | F1 positions | F1 orientations | uncertainty pos. | uncertainty"
            " orient. | conflict pos. | conflict orient. |"
        ),
        "|---:|---:|---:|---:|---:|---:|---:|",
    ]
    s = {name: summarize(res["metrics"]) for name, res in results.items()}
    n = len(next(iter(s.values()))["f1"][0])
    for step in [r for r in report_at if 1 <= r <= n]:
        i = step - 1
        cells = [
            f"{s[d][k][0][i]:.3f}"
            for k in ("f1", "uncertainty", "conflict")
            for d in ("positions", "orientations")
        ]
        lines.append(f"| {step} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run(cfg: Config, quiet: bool = False) -> dict:
    from tqdm import tqdm

    rng = np.random.default_rng(cfg.seed)
    domains = [
        Domain("positions", cfg.position_extent),
        Domain("orientations", cfg.orientation_extent),
    ]
    results = {}
    with tqdm(
        total=len(domains) * cfg.n_observations,
        desc="fusing observations",
        unit="step",
        disable=quiet,
        file=sys.stderr,
    ) as bar:
        for d in domains:
            bar.set_postfix_str(d.name)
            results[d.name] = run_domain(d, cfg, rng, bar)
    return results


def parse_args(argv=None):
    p = argparse.ArgumentParser(
        prog="synthetic_evaluation",
        description=(
            "Sec. VI-A of Kaiser & Asfour: fuse selective observations drawn from random"
            " half-plane ground truths; write F1 / uncertainty / conflict (CSV, Fig. 9-style PNG,"
            " Fig. 7-style PNG)."
        ),
    )
    p.add_argument(
        "--config",
        default=None,
        help="YAML file with defaults (default: config/synthetic_evaluation.yaml)",
    )
    for f in fields(Config):
        if f.name == "report_at":
            p.add_argument("--report-at", type=int, nargs="+", default=None)
        else:
            typ = type(f.default) if not isinstance(f.default, float) else float
            p.add_argument("--" + f.name.replace("_", "-"), type=typ, default=None)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    return p.parse_args(argv)


def main(argv=None) -> int:
    args = parse_args(argv)
    cfg = Config.from_yaml(args.config or config_path("synthetic_evaluation.yaml"))
    for f in fields(Config):
        value = getattr(args, f.name, None)
        if value is not None:
            setattr(cfg, f.name, value)
    out = Path(cfg.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results = run(cfg, quiet=args.quiet)
    elapsed = time.perf_counter() - t0
    write_csv(out / "fig9.csv", results)
    plot_fig9(out / "fig9.png", results, cfg)
    plot_example(out / "fig7_examples.png", results, cfg)
    print(markdown_table(results, cfg.report_at))
    print(f"\nconfig: {asdict(cfg)}")
    print(
        f"{cfg.n_truths} ground truths x {cfg.n_observations} observations x 2 domains in"
        f" {elapsed:.1f} s"
    )
    print(f"wrote {out / 'fig9.csv'}, {out / 'fig9.png'}, {out / 'fig7_examples.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
