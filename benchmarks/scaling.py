"""The scaling study (the paper's Figure 8): time per iteration against links and frames.

    python benchmarks/scaling.py [--iterations 5] [--rounds 2] [--paper-max-variables 1100]

Planar arms of 2 to 10 links (rotary servos, link lengths as design parameters, a 1 kg payload)
moving their hand along a path of 8 to 256 frames, generated here as specs. For each size,
the median time of one force-driven iteration of comorph's edit loop and of the paper's
pipeline (comorph.baselines, finite differences in batches), interleaved in rounds in this
process. The paper's pipeline is cubic in the number of variables (dense SVD, dense SLSQP), so
it runs only up to --paper-max-variables. Growth exponents are fitted with numpy.polyfit on
log-log data; the plot goes to benchmarks/scaling.png.
"""

from __future__ import annotations

# isort: off
import common  # noqa: F401  (first, before numpy: pins BLAS to one thread)
# isort: on

import argparse
import time

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import comorph
from common import BENCHMARKS, interleaved, iteration_time, markdown_table
from comorph import OptimizeOptions
from comorph.baselines import PaperPipeline

LINKS = [2, 4, 6, 8, 10]
FRAMES = [8, 16, 32, 64, 128, 256]
REACH = 0.8  # m, total arm length


def joint_trajectory(links: int, frames: int) -> np.ndarray:
    """(frames, links) joint angles (rad): a curled arm sweeping smoothly, well inside its limits."""
    t = np.linspace(0.0, 1.0, frames)
    base = np.array([np.deg2rad(70.0)] + [np.deg2rad(-100.0 / links)] * (links - 1))
    phase = np.arange(links)
    return base + 0.25 * np.sin(np.pi * t[:, None] + phase) - 0.25 * np.sin(phase)


def hand_positions(q: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Forward kinematics of the planar chain in the x-z plane (joints about -y: + lifts)."""
    angles = np.cumsum(q, axis=1)
    return np.stack([np.cos(angles) @ lengths, np.zeros(len(q)), np.sin(angles) @ lengths], axis=1)


def planar_arm_spec(links: int, frames: int) -> dict:
    length = REACH / links
    q = joint_trajectory(links, frames)
    targets = hand_positions(q, np.full(links, length))
    spec = {
        "name": f"planar_arm_{links}links_{frames}frames",
        "parameters": {f"link{i + 1}_length": {"value": length, "lower": 0.5 * length, "upper": 1.5 * length} for i in range(links)},
        "links": [
            {
                "name": f"link{i + 1}",
                "parent": "base" if i == 0 else f"link{i}",
                "joint": {"name": f"joint{i + 1}", "axis": [0, -1, 0], "anchor": "start" if i == 0 else "end",
                          "lower_deg": -30.0 if i == 0 else -170.0, "upper_deg": 210.0 if i == 0 else 170.0},
                "length": f"link{i + 1}_length", "width": 0.03, "height": 0.03, "density": 1000.0,
            }
            for i in range(links)
        ],
        "payloads": [{"name": "object", "link": f"link{links}", "mass": 1.0}],
        "end_effectors": [{"name": "hand", "link": f"link{links}"}],
        "actuators": [{"type": "rotary", "name": f"servo{i + 1}", "joint": f"joint{i + 1}"} for i in range(links)],
        "task": {"frames": frames, "duration": 2.0, "initial_pose_deg": np.rad2deg(q[0]).tolist(), "targets": {"hand": targets.tolist()}},
    }
    return spec


def planar_arm_problem(links: int, frames: int):
    problem = comorph.problem_from_spec(comorph.with_transcription(comorph.parse_spec(planar_arm_spec(links, frames)), comorph.Transcription.FRAMES))
    # The generator's kinematics must be the robot's: check the hand at the first frame.
    q0 = joint_trajectory(links, frames)[0]
    reached = problem.robot.end_effector_positions(q0, problem.robot.design_values).full().ravel()
    assert np.allclose(reached, hand_positions(q0[None], np.full(links, REACH / links))[0], atol=1e-12)
    return problem


def iteration_medians(problem, x0, iterations: int, rounds: int, paper: bool) -> tuple[float | None, str, float | None]:
    """Median time of comorph's accepted iterations after the first of each round (None if there
    are none) and how its run stopped; the median paper iteration (None if not run or failed).
    The two alternate round by round."""
    stops = []
    pipeline = PaperPipeline(problem) if paper else None

    def ours():
        result = comorph.optimize(problem, x0, OptimizeOptions(iterations=iterations + 1, strategy=comorph.ForceStrategy.PAPER))
        stops.append(f"stopped after {len(result.history)} iteration(s): {result.stop_reason.value}")
        return [iteration_time(r.timings) for r in result.history[1:]]  # the first one warms CasADi and SuperLU up

    def theirs():
        return [iteration_time(h.timings) for h in pipeline.run(x0, 1)]

    samples = interleaved({"ours": ours, "paper": theirs} if paper else {"ours": ours}, rounds if paper else 1)
    median = {name: float(np.median(times)) if times else None for name, times in samples.items()}
    return median["ours"], stops[-1], median.get("paper")


def exponent(sizes, times) -> float:
    return float(np.polyfit(np.log(sizes), np.log(times), 1)[0])


def run(iterations: int = 5, rounds: int = 2, paper_max_variables: int = 1100, plot_path=BENCHMARKS / "scaling.png") -> str:
    ours, paper, variables, stops = {}, {}, {}, {}
    t_start = time.perf_counter()
    for links in LINKS:
        for frames in FRAMES:
            problem = planar_arm_problem(links, frames)
            x0 = problem.initial_guess()
            variables[links, frames] = problem.layout.size
            seconds, stops[links, frames], paper_seconds = iteration_medians(problem, x0, iterations, rounds, problem.layout.size <= paper_max_variables)
            if seconds is not None:
                ours[links, frames] = seconds
            if paper_seconds is not None:
                paper[links, frames] = paper_seconds
    wall = time.perf_counter() - t_start

    def cell(table, key):
        return f"{table[key] * 1e3:.1f}" if key in table else "—"

    rows = []
    for links in LINKS:
        for frames in FRAMES:
            key = (links, frames)
            ratio = f"{paper[key] / ours[key]:.0f}x" if key in paper and key in ours else "—"
            ours_cell = cell(ours, key) if key in ours else stops[key]
            rows.append([links, frames, variables[key], ours_cell, cell(paper, key), ratio])
    table = markdown_table(["links", "frames", "variables P", "comorph (ms / iteration)", "paper pipeline (ms / iteration)", "speed-up"], rows)

    def fitted(table, sizes, key_of) -> tuple[str, str]:
        """(range, exponent) over the sizes present in the table; dashes for fewer than two."""
        present = [n for n in sizes if key_of(n) in table]
        if len(present) < 2:
            return "—", "—"
        return f"{present[0]}-{present[-1]}", f"{exponent(present, [table[key_of(n)] for n in present]):.2f}"

    fits = []
    for links in LINKS:
        key_of = lambda f, links=links: (links, f)  # noqa: E731
        upper = [f for f in FRAMES if f >= 64]
        fits.append([f"frames, at {links} links", *fitted(ours, FRAMES, key_of), fitted(ours, upper, key_of)[1], *fitted(paper, FRAMES, key_of)])
    for frames in FRAMES:
        key_of = lambda n, frames=frames: (n, frames)  # noqa: E731
        fits.append([f"links, at {frames} frames", *fitted(ours, LINKS, key_of), "", *fitted(paper, LINKS, key_of)])
    fit_table = markdown_table(["growth in", "comorph range", "comorph exponent", "comorph exponent, 64-256 frames", "paper range", "paper exponent"], fits)

    figure, (by_frames, by_links) = plt.subplots(1, 2, figsize=(11, 4.2))
    colours = plt.cm.viridis(np.linspace(0, 0.9, len(LINKS)))
    for colour, links in zip(colours, LINKS):
        sizes = [f for f in FRAMES if (links, f) in ours]
        by_frames.loglog(sizes, [ours[links, f] * 1e3 for f in sizes], "o-", color=colour, label=f"comorph, {links} links")
        paper_sizes = [f for f in FRAMES if (links, f) in paper]
        if paper_sizes:
            by_frames.loglog(paper_sizes, [paper[links, f] * 1e3 for f in paper_sizes], "s--", color=colour, label=f"paper pipeline, {links} links")
    by_frames.set_xticks(FRAMES, [str(f) for f in FRAMES])
    by_frames.minorticks_off()
    by_frames.set_xlabel("frames")
    by_frames.set_ylabel("time per iteration (ms)")
    by_frames.legend(fontsize=6, ncol=2)
    by_frames.grid(True, which="both", alpha=0.3)
    colours = plt.cm.plasma(np.linspace(0, 0.9, len(FRAMES)))
    for colour, frames in zip(colours, FRAMES):
        sizes = [n for n in LINKS if (n, frames) in ours]
        by_links.loglog(sizes, [ours[n, frames] * 1e3 for n in sizes], "o-", color=colour, label=f"comorph, {frames} frames")
        paper_sizes = [n for n in LINKS if (n, frames) in paper]
        if paper_sizes:
            by_links.loglog(paper_sizes, [paper[n, frames] * 1e3 for n in paper_sizes], "s--", color=colour, label=f"paper pipeline, {frames} frames")
    by_links.set_xticks(LINKS, [str(n) for n in LINKS])
    by_links.minorticks_off()
    by_links.set_xlabel("links")
    by_links.set_ylabel("time per iteration (ms)")
    by_links.legend(fontsize=6, ncol=2)
    by_links.grid(True, which="both", alpha=0.3)
    figure.suptitle("Time per iteration, planar arms with rotary servos (cf. the paper's Figure 8)")
    figure.tight_layout()
    figure.savefig(plot_path, dpi=120)
    plt.close(figure)

    notes = (
        f"Per size, {rounds} rounds of {iterations} force-driven comorph iterations (after one warm-up iteration each) and one "
        f"iteration of the paper's pipeline (finite differences in batches, see Table 1), interleaved; medians "
        f"(reduced counts, to keep the study to minutes; {wall:.0f} s in all). The paper's pipeline ran up to "
        f"{paper_max_variables} variables: it is cubic in them (dense SVD and SLSQP), seconds per iteration at 1000. "
        "One iteration = linearisation + step solve(s) + retraction(s)."
    )
    return f"{notes}\n\n{table}\n\nFitted growth exponents (time ~ size^k, numpy.polyfit on log-log):\n\n{fit_table}\n\n![time per iteration]({plot_path.name})\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--paper-max-variables", type=int, default=1100)
    args = parser.parse_args()
    print(run(args.iterations, args.rounds, args.paper_max_variables))


if __name__ == "__main__":
    main()
