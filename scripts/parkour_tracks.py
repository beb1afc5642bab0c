"""The largest gap, hurdle and step each policy passes on the evaluator's tracks (issue 25's PIE table).

    python scripts/parkour_tracks.py pie=P/policy.onnx blind=B/policy.onnx --seeds 5 --out OUT

Each policy walks `--seeds` seeded tracks of each type (`--types`; tiles of rising difficulty,
`legged-rl eval --track`'s walk) on its own target model; per walk the highest difficulty among
the tiles fully crossed and what it means physically (a gap's width, a bar's or a step's height).
Writes OUT/parkour.json and OUT/parkour.md.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

from legged_rl.errors import UserError
from legged_rl.eval.track import TrackSettings, physical_difficulty, track_config, walk_track


def passed_size(walk: dict, kind: str, settings: TrackSettings) -> float:
    """The physical size of the hardest tile crossed (0 where none was: the walk never left tile 0)."""
    if walk["difficulty_passed"] is None:
        return 0.0
    [size] = physical_difficulty(track_config(kind, settings), kind, walk["difficulty_passed"]).values()
    return size


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("policies", nargs="+", metavar="NAME=POLICY")
    p.add_argument("--types", nargs="+", default=["gaps", "hurdles", "high_steps"])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--tiles", type=int, default=6)
    p.add_argument("--speed", type=float, default=0.5)
    p.add_argument("--out", type=Path, required=True)
    args = p.parse_args(argv)
    results: dict[str, dict] = {}
    try:
        for item in args.policies:
            name, sep, path = item.partition("=")
            if not (sep and name and Path(path).is_file()):
                raise UserError(f"'{item}' is not NAME=POLICY with POLICY an exported policy file")
            results[name] = {"policy": path}
            for kind in args.types:
                walks = []
                for seed in range(args.seeds):
                    settings = TrackSettings(
                        types=[kind], num_tiles=args.tiles, speed_mps=args.speed, seed=seed
                    )
                    walk = walk_track(Path(path), None, kind, settings)
                    walks.append({**walk, "passed_m": passed_size(walk, kind, settings)})
                sizes = [w["passed_m"] for w in walks]
                results[name][kind] = {
                    "passed_m": sizes,
                    "median_m": statistics.median(sizes),
                    "max_m": max(sizes),
                    "crossed_all": sum(w["crossed"] for w in walks),
                    "outcomes": [w["outcome"] for w in walks],
                    "distance_m": [round(w["distance_m"], 2) for w in walks],
                }
                print(f"{name} {kind}: {sizes}", flush=True)
    except UserError as err:
        print(f"parkour_tracks: {err}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "parkour.json").write_text(
        json.dumps({"settings": vars(args) | {"out": str(args.out)}, "policies": results}, indent=1)
    )
    lines = [
        "| policy | "
        + " | ".join(f"{k}: median / largest passed (cm), whole tracks" for k in args.types)
        + " |"
    ]
    lines.append("|---|" + "---|" * len(args.types))
    for name, r in results.items():
        cells = [
            f"{r[k]['median_m'] * 100:.1f} / {r[k]['max_m'] * 100:.1f}, {r[k]['crossed_all']}/{args.seeds}"
            for k in args.types
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    (args.out / "parkour.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
