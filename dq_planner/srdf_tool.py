# Copyright 2026 The dq_planner Authors
# SPDX-License-Identifier: Apache-2.0
"""Write an SRDF's ``disable_collisions`` for a robot, as MoveIt Setup Assistant does.

The first step for a new robot: self-collision checks every pair of bodies unless an SRDF
disables it, and a mesh robot checks each pair at mesh cost. A pair of links is disabled
when it is ``Adjacent`` (bodies on the same or adjacent joints: never checked anyway),
in collision at the ``Default`` pose (the middle of the limits, where the node's tests
start), in collision in every random configuration drawn (``Always``), or in none of
them (``Never``); joints outside the chain (fingers) are sampled at their limits and
between. Sampled with the node's own collision model (the URDF's collision
geometry on Pinocchio and coal), so the SRDF matches what the node would check.
Usage: ``dq_planner_srdf ROBOT.urdf BASE_LINK TIP_LINK [--samples N] [--output FILE]``.
"""

from __future__ import annotations

import argparse
from collections import defaultdict
import itertools
import sys
from xml.sax.saxutils import quoteattr

from dq_planner.collision import CollisionScene, RobotGeometry
from dq_planner.config import CollisionConfig
from dq_planner.errors import DqPlannerError
from dq_planner.robot import load_chain, RobotChain
from dq_planner.scene import PlanningScene
from lxml import etree
import numpy as np


# Random configurations drawn when none is given (MoveIt Setup Assistant's default) [-].
DEFAULT_SAMPLES = 10000
SAMPLE_SEED = 0


def disabled_link_pairs(chain: RobotChain, samples: int = DEFAULT_SAMPLES,
                        seed: int = SAMPLE_SEED) -> dict[tuple[str, str], str]:
    """Return the link pairs to disable and why ('Adjacent', 'Default', 'Always', 'Never').

    A link pair is in collision when any pair of their bodies is (clearance below 0). The
    joints outside the chain (fingers) take a third of the samples each at their lower
    limits, in the middle and at their upper limits (at zero where a limit is missing).
    """
    geometry = RobotGeometry(chain, CollisionConfig(sampled_pairs=0), disabled=set())
    scene = CollisionScene(geometry, PlanningScene())
    ends = [(j.lower, j.upper) if np.isfinite([j.lower, j.upper]).all() else (0.0, 0.0)
            for j in chain.outside_joints]
    outside = [PlanningScene((), tuple((j.name, float(low + share * (high - low)))
                                       for j, (low, high) in zip(chain.outside_joints, ends)))
               for share in (0.0, 0.5, 1.0)]
    links = geometry.links
    checked = {(a, b) for a, b in geometry.self_pairs}
    by_links = defaultdict(list)
    for k, (a, b) in enumerate(geometry.self_pairs):
        by_links[tuple(sorted((links[a], links[b])))].append(k)
    reasons = {}
    for a, b in itertools.combinations(range(len(links)), 2):
        pair = tuple(sorted((links[a], links[b])))
        if pair[0] != pair[1] and (a, b) not in checked and pair not in by_links:
            reasons[pair] = 'Adjacent'
    rng = np.random.default_rng(seed)
    default = scene.self_collisions(chain.center)
    hits = np.zeros(len(geometry.self_pairs), dtype=int)
    for i, part in enumerate(np.array_split(chain.random_configuration(rng, samples), 3)):
        posed = CollisionScene(geometry, outside[i]) if chain.outside_joints else scene
        for q in part:
            hits += posed.self_collisions(q)
    for pair, bodies in by_links.items():
        if default[bodies].any():
            reasons[pair] = 'Default'
        elif np.all(hits[bodies] == samples):
            reasons[pair] = 'Always'
        elif not hits[bodies].any():
            reasons[pair] = 'Never'
    return reasons


def srdf_text(robot_name: str, reasons: dict[tuple[str, str], str]) -> str:
    """Return an SRDF document holding one ``disable_collisions`` per pair."""
    lines = ['<?xml version="1.0"?>', f'<robot name={quoteattr(robot_name)}>']
    lines += [f'  <disable_collisions link1={quoteattr(a)} link2={quoteattr(b)} '
              f'reason="{reason}"/>' for (a, b), reason in sorted(reasons.items())]
    return '\n'.join(lines + ['</robot>', ''])


def main(argv: list[str] | None = None) -> int:
    """Write the SRDF of a URDF's chain to a file or stdout."""
    parser = argparse.ArgumentParser(prog='dq_planner_srdf', description=__doc__.splitlines()[0])
    parser.add_argument('urdf', help='URDF file (meshes found as the node finds them)')
    parser.add_argument('base_link')
    parser.add_argument('tip_link')
    parser.add_argument('--samples', type=int, default=DEFAULT_SAMPLES,
                        help=f'random configurations (default {DEFAULT_SAMPLES})')
    parser.add_argument('--output', help='SRDF file to write (default: stdout)')
    args = parser.parse_args(argv)
    if args.samples < 1:
        parser.error('--samples must be at least 1')
    try:
        chain = load_chain(args.urdf, args.base_link, args.tip_link)
        reasons = disabled_link_pairs(chain, args.samples)
    except DqPlannerError as error:
        print(f'dq_planner_srdf: {error}', file=sys.stderr)
        return 1
    name = etree.fromstring(chain.urdf_xml.encode('utf-8')).get('name', 'robot')
    text = srdf_text(name, reasons)
    if args.output:
        with open(args.output, 'w', encoding='utf-8') as out:
            out.write(text)
    else:
        sys.stdout.write(text)
    counts = defaultdict(int)
    for reason in reasons.values():
        counts[reason] += 1
    print(f'dq_planner_srdf: {len(reasons)} pairs disabled ('
          + ', '.join(f'{n} {r}' for r, n in sorted(counts.items())) + ')', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
