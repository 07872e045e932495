"""``./kuavo compare BAG BAG ...``: several runs of one scenario side by side, in the style of Fig. 5.

ROS-free, from the bags alone (:func:`kuavo_bringup.review.load_series`), so any two runs
compare: CDM-MPC against the SRBM-MPC baseline on the identical scenario (the paper's
Case 1), two seeds, or another controller's bag with this project's topics against ours.

``compare.png``: hip and knee pitch (left leg solid, right dashed), torso pitch, torso tilt
and CoM height against time, one colour per run, with an optional shaded span (the
disturbance). ``compare.json``: each run's review summary (:func:`kuavo_bringup.review.summarize`),
and for every run after the first its largest difference from the first over their common
stamps (torso pitch [deg], CoM height [m], each joint [deg]) and the stamp where the torso's
pitch difference peaks; identical bags differ by exactly 0.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from kuavo_bringup.review import RunSeries, detect_jumps, find_bags, load_series, summarize
from kuavo_description.model import KuavoModel, load_kuavo

LEG_JOINTS = ("hip_pitch", "knee_pitch")


def differences(first: RunSeries, other: RunSeries) -> dict:
    """The largest |other − first| over the stamps both runs have (raises if they share none)."""
    common, i, j = np.intersect1d(np.round(first.t, 6), np.round(other.t, 6), return_indices=True)
    if common.size == 0:
        raise ValueError("the runs share no stamps")
    pitch = np.abs(other.pitch_deg[j] - first.pitch_deg[i])
    joints = {
        name: float(np.degrees(np.abs(other.joints[name][j] - first.joints[name][i]).max()))
        for name in first.joints
        if name in other.joints
    }
    return {
        "common_stamps": int(common.size),
        "torso_pitch_deg": float(pitch.max()),
        "torso_pitch_peak_at_s": float(common[np.argmax(pitch)]),
        "com_height_m": float(np.abs(other.p_W_com[j, 2] - first.p_W_com[i, 2]).max()),
        "joints_deg": joints,
    }


def plot(runs: list[tuple[str, RunSeries]], path: Path, title: str, span: tuple[float, float] | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(5, 1, figsize=(9, 11), sharex=True, constrained_layout=True)
    for k, (label, s) in enumerate(runs):
        color = f"C{k}"
        for a, joint in zip(ax[:2], LEG_JOINTS, strict=True):
            for side, style in (("l", "-"), ("r", "--")):
                name = f"{side}_{joint}"
                if name in s.joints:
                    a.plot(s.t, np.degrees(s.joints[name]), style, color=color, lw=1.0, label=f"{label} {name}")
        ax[2].plot(s.t, s.pitch_deg, color=color, label=label)
        ax[3].plot(s.t, s.tilt_deg, color=color, label=label)
        ax[4].plot(s.t, s.p_W_com[:, 2], color=color, label=label)
    units = ("hip pitch [deg]", "knee pitch [deg]", "torso pitch [deg]", "tilt [deg]", "CoM z [m]")
    for a, unit in zip(ax, units, strict=True):
        if span is not None:
            a.axvspan(*span, color="tab:red", alpha=0.12, lw=0)
        a.set_ylabel(unit)
        a.grid(alpha=0.3)
        a.legend(loc="upper left", fontsize=7, ncol=2)
    ax[-1].set_xlabel("time [s]")
    fig.suptitle(title + ("" if span is None else f" (shaded: {span[0]:g}–{span[1]:g} s)"))
    fig.savefig(path, dpi=100)
    plt.close(fig)


def compare(
    paths: list[Path],
    out: Path,
    labels: list[str] | None = None,
    span: tuple[float, float] | None = None,
    kuavo: KuavoModel | None = None,
    quiet: bool = False,
) -> dict:
    """Compare the bags at or under ``paths`` (in order; ``labels`` default to each bag's folder
    name); write ``compare.png`` and ``compare.json`` into ``out`` and return the JSON's content.

    Raises:
        FileNotFoundError: a path holds no bag.
        ValueError: fewer than two bags, labels that do not match them, or a bag without the
            topics a review needs.
    """
    bags = []
    for path in paths:
        found = find_bags(path)
        if not found:
            raise FileNotFoundError(f"no rosbag2 directory (metadata.yaml) at or under {path}")
        bags += found
    if len(bags) < 2:
        raise ValueError(f"compare needs at least two bags, found {len(bags)}")
    labels = labels or [bag.parent.name for bag in bags]
    if len(labels) != len(bags) or len(set(labels)) != len(labels):
        raise ValueError(f"{len(bags)} bags need as many distinct labels, got {labels}")
    kuavo = kuavo or load_kuavo()
    runs = [(label, load_series(bag, kuavo)) for label, bag in zip(labels, bags, strict=True)]
    (_, first), result = runs[0], {"span_s": None if span is None else list(span), "runs": {}}
    for (label, series), bag in zip(runs, bags, strict=True):
        entry = {"bag": str(bag), "summary": summarize(series, detect_jumps(series))}
        if series is not first:
            entry["difference_from_first"] = differences(first, series)
        result["runs"][label] = entry
    out.mkdir(parents=True, exist_ok=True)
    plot(runs, out / "compare.png", " vs ".join(labels), span)
    (out / "compare.json").write_text(json.dumps(result, indent=2) + "\n")
    if not quiet:
        for label, entry in result["runs"].items():
            s = entry["summary"]
            line = (
                f"{label}: {len(s['jumps'])} jump(s), all landed: {s['all_landed']}, fallen: {s['fallen']}, "
                f"peak tilt {s['peak_tilt_deg']:.1f}°"
            )
            if "difference_from_first" in entry:
                d = entry["difference_from_first"]
                line += (
                    f"; from {labels[0]}: torso pitch up to {d['torso_pitch_deg']:.1f}° "
                    f"(at {d['torso_pitch_peak_at_s']:.3f} s), CoM height up to {d['com_height_m'] * 100:.1f} cm"
                )
            print(line)
        print(f"wrote {out / 'compare.png'} and {out / 'compare.json'}")
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="kuavo compare", description=__doc__.splitlines()[0])
    parser.add_argument("paths", type=Path, nargs="+", help="bag directories or run folders (two bags or more)")
    parser.add_argument("--out", type=Path, default=Path("."), help="folder for compare.png and compare.json")
    parser.add_argument("--labels", nargs="+", default=None, help="one name per bag (default: the bag's folder)")
    parser.add_argument("--span", type=float, nargs=2, default=None, metavar=("T0", "T1"), help="shade [T0, T1] s")
    args = parser.parse_args(argv)
    try:
        compare(args.paths, args.out, args.labels, tuple(args.span) if args.span else None)
    except (FileNotFoundError, ValueError) as exc:
        print(f"kuavo compare: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
