#!/usr/bin/python3
"""FLOW's figureeight0 rebuilt in SUMO and driven the way FLOW drives it, with the hand controllers
of examples/figure_eight_pacing.cpp: how fast one controlled vehicle can make the fleet go in SUMO
against FLOW's pass bar (0.95 x 7.3 = 6.9 m/s fleet mean over the episode), beside the same
controllers in traad (docs/reproduction.md, "The figure-eight solved").

The scenario, as flow/networks/figure_eight.py and flow/benchmarks/figureeight0.py define it:
- nodes centre (junction radius (2.9 + 3.3)/2 m), right, top, left, bottom at r = 30 m, all of
  type "priority"; the straight bottom -> centre -> top has priority 78, right -> centre -> left 46
  (the vertical straight has the right of way); two 3/4-circle arcs; one lane, 30 m/s; netconvert
  with internal links and no turnarounds;
- 14 vehicles spaced evenly along the loop from the start of the "bottom" edge, at rest, the
  controlled vehicle last (FLOW's uniform start; traad's FigureEightStart::flow);
- vehicle types: SUMO's IDM, length 5, minGap 2.5, accel 2.6, decel 1.5 (humans) / 7.5
  (controlled), tau 1, speed mode 1 ("obey safe speed": SUMO only caps the speed at the safe
  speed behind the leader);
- each step, for every vehicle outside the junction, FLOW's IDMController (v0 30, T 1, a 1,
  b 1.5, delta 4, s0 2) on the headway from getLeader plus minGap, with noise
  sqrt(dt) N(0, 0.2), applied as slowDown(v + a dt, 1e-3); inside the junction FLOW hands the
  vehicle to SUMO, and so does this script; dt = 0.1 s, 1500 steps;
- `--collision.check-junctions true` (as FLOW starts SUMO), no teleports.

The controlled vehicle is driven by IDM (the baseline), by the FollowerStopper at pace U, or stands
for T s and then paces at U: the controllers of examples/figure_eight_pacing.cpp, with its gap
and leader from getLeader (SUMO resolves the crossing). Prints one markdown row per controller:
the fleet mean speed over the episode and over its last 50 s (mean over episodes), and the
number of episodes with a collision.

    /usr/bin/python3 examples/figure_eight_sumo.py [--episodes 5] [--jobs 2] [--paces 5,6,7,8]
        [--gathers 30,60] [--gather-paces 6,7] [--smoke]

Needs sumo and its TraCI client (./scripts/install-deps.sh --sumo).
"""
import argparse
import math
import multiprocessing
import os
import random
import subprocess
import sys
import tempfile

SUMO_TOOLS = '/usr/share/sumo/tools'
sys.path.append(SUMO_TOOLS)
os.environ.setdefault('SUMO_HOME', '/usr/share/sumo')
try:
    import traci  # noqa: E402
except ImportError:
    traci = None

R = 30.0
DT = 0.1
CYCLE = ['bottom', 'top', 'upper_ring', 'right', 'left', 'lower_ring']
VEHICLES = 14
LENGTH = 5.0
MIN_GAP = 2.5


def build_network(directory):
    """Writes FLOW's figure-eight and converts it; returns the .net.xml path."""
    def arc(f, t0, t1, points=40):
        return ' '.join('%.4f,%.4f' % f(t0 + (t1 - t0) * k / (points - 1)) for k in range(points))
    upper = arc(lambda t: (R * (1 - math.cos(t)), R * (1 + math.sin(t))), 0.0, 1.5 * math.pi)
    lower = arc(lambda t: (-R + R * math.cos(t), -R + R * math.sin(t)), 0.5 * math.pi, 2.0 * math.pi)
    with open(os.path.join(directory, 'f8.nod.xml'), 'w') as f:
        f.write(f'''<nodes>
  <node id="center" x="0" y="0" radius="{(2.9 + 3.3) / 2}" type="priority"/>
  <node id="right" x="{R}" y="0" type="priority"/>
  <node id="top" x="0" y="{R}" type="priority"/>
  <node id="left" x="{-R}" y="0" type="priority"/>
  <node id="bottom" x="0" y="{-R}" type="priority"/>
</nodes>
''')
    with open(os.path.join(directory, 'f8.edg.xml'), 'w') as f:
        f.write(f'''<edges>
  <edge id="bottom" type="t" priority="78" from="bottom" to="center" length="{R}"/>
  <edge id="top" type="t" priority="78" from="center" to="top" length="{R}"/>
  <edge id="right" type="t" priority="46" from="right" to="center" length="{R}"/>
  <edge id="left" type="t" priority="46" from="center" to="left" length="{R}"/>
  <edge id="upper_ring" type="t" from="top" to="right" length="{1.5 * math.pi * R}" shape="{upper}"/>
  <edge id="lower_ring" type="t" from="left" to="bottom" length="{1.5 * math.pi * R}" shape="{lower}"/>
</edges>
''')
    with open(os.path.join(directory, 'f8.typ.xml'), 'w') as f:
        f.write('<types>\n  <type id="t" numLanes="1" speed="30"/>\n</types>\n')
    with open(os.path.join(directory, 'f8.rou.xml'), 'w') as f:
        f.write(f'''<routes>
  <vType id="human" carFollowModel="IDM" length="{LENGTH}" minGap="{MIN_GAP}" accel="2.6" decel="1.5" tau="1" maxSpeed="30"/>
  <vType id="rl" carFollowModel="IDM" length="{LENGTH}" minGap="{MIN_GAP}" accel="2.6" decel="7.5" tau="1" maxSpeed="30"/>
</routes>
''')
    net = os.path.join(directory, 'f8.net.xml')
    subprocess.check_call(['netconvert', '-n', directory + '/f8.nod.xml', '-e', directory + '/f8.edg.xml',
                           '-t', directory + '/f8.typ.xml', '-o', net, '--no-internal-links', 'false',
                           '--no-turnarounds', 'true'], stdout=subprocess.DEVNULL)
    return net


def loop_lanes(conn):
    """The lanes of one pass round the loop in driving order, internal lanes included."""
    lanes = []
    for k, edge in enumerate(CYCLE):
        lanes.append(edge + '_0')
        following = CYCLE[(k + 1) % len(CYCLE)] + '_0'
        link = [l for l in conn.lane.getLinks(edge + '_0') if l[0] == following]
        via = link[0][4] if link else ''
        while via:  # the junction's internal lanes between this edge and the next
            lanes.append(via)
            nxt = conn.lane.getLinks(via)
            via = nxt[0][4] if nxt and nxt[0][4] else ''
    return lanes


def place(lanes, lengths, x):
    """(edge index in CYCLE, position on it) of loop position x; a position inside the junction
    moves to the start of the next edge (vehicles cannot depart on an internal lane)."""
    for lane, length in zip(lanes, lengths):
        if x < length:
            if lane.startswith(':'):
                break
            return CYCLE.index(lane[:-2]), x
        x -= length
    nxt = lanes[(lanes.index(lane) + 1) % len(lanes)]
    return CYCLE.index(nxt[:-2]), 0.0


def idm(v, headway, v_lead):
    """FLOW's IDMController acceleration (m/s^2) without noise."""
    h = max(headway, 1e-3)
    s_star = 0.0 if v_lead is None else 2.0 + max(0.0, v * 1.0 + v * (v - v_lead) / (2.0 * math.sqrt(1.0 * 1.5)))
    return 1.0 * (1.0 - (v / 30.0) ** 4 - (s_star / h) ** 2)


def follower_stopper_speed(gap, v, v_lead, desired):
    """Stern et al.'s FollowerStopper command (traad/env/follower_stopper.hpp)."""
    dv = min(v_lead - v, 0.0)
    dx1, dx2, dx3 = 4.5 + dv * dv / 3.0, 5.25 + dv * dv / 2.0, 6.0 + dv * dv / 1.0
    w = min(max(v_lead, 0.0), desired)
    if gap <= dx1:
        return 0.0
    if gap <= dx2:
        return w * (gap - dx1) / (dx2 - dx1)
    if gap <= dx3:
        return w + (desired - w) * (gap - dx2) / (dx3 - dx2)
    return desired


def episode(args):
    """One episode: (fleet mean speed over the episode, over the last 50 s, collided)."""
    net, routes, seed, gather_s, pace, steps = args
    label = 'f8-%d-%s-%s' % (seed, gather_s, pace)
    traci.start(['sumo', '-n', net, '-r', routes, '--step-length', str(DT), '--no-step-log',
                 '--no-warnings', 'true', '--collision.check-junctions', 'true', '--time-to-teleport', '-1',
                 '--seed', str(seed)], label=label)
    conn = traci.getConnection(label)
    rng = random.Random(seed)
    lanes = loop_lanes(conn)
    lengths = [conn.lane.getLength(l) for l in lanes]
    loop = sum(lengths)
    ids = []
    for k in range(VEHICLES):  # evenly spaced along the whole loop, at rest
        e, x = place(lanes, lengths, k * loop / VEHICLES)
        vid = 'v%02d' % k
        conn.route.add('r' + vid, (CYCLE[e:] + CYCLE[:e]) * 50)
        conn.vehicle.add(vid, 'r' + vid, typeID='rl' if k == VEHICLES - 1 else 'human',
                         departPos='%.3f' % x, departSpeed='0')
        ids.append(vid)
    controlled = ids[-1]
    conn.simulationStep()
    for vid in ids:
        conn.vehicle.setSpeedMode(vid, 1)
    fleet, collided = [], False
    for step in range(steps):
        speed = {vid: conn.vehicle.getSpeed(vid) for vid in ids}
        for vid in ids:
            if conn.vehicle.getRoadID(vid).startswith(':'):
                continue  # FLOW: inside the junction SUMO drives
            v = speed[vid]
            lead = conn.vehicle.getLeader(vid, 2000.0)
            v_lead = speed[lead[0]] if lead and lead[0] else None
            headway = lead[1] + MIN_GAP if v_lead is not None else 1e3
            if vid == controlled and pace is not None:
                if step * DT < gather_s:
                    a = -3.0
                else:
                    v_cmd = follower_stopper_speed(headway, v, v if v_lead is None else v_lead, pace)
                    a = (v_cmd - v) / DT
                a = max(-3.0, min(3.0, a))
            else:
                a = idm(v, headway, v_lead) + math.sqrt(DT) * rng.gauss(0.0, 0.2)
            conn.vehicle.slowDown(vid, max(v + a * DT, 0.0), 1e-3)
        conn.simulationStep()
        collided = collided or conn.simulation.getCollidingVehiclesNumber() > 0
        fleet.append(sum(conn.vehicle.getSpeed(v) for v in ids) / VEHICLES)
    conn.close()
    last = fleet[-min(len(fleet), int(round(50.0 / DT))):]
    return sum(fleet) / len(fleet), sum(last) / len(last), collided


def main():
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--episodes', type=int, default=5)
    p.add_argument('--jobs', type=int, default=2)
    p.add_argument('--paces', default='5,6,7,8', help='U of the pace rows, m/s (comma-separated)')
    p.add_argument('--gathers', default='30,60', help='T of the gather rows, s (comma-separated)')
    p.add_argument('--gather-paces', default='6,7', help='U after gathering, m/s (comma-separated)')
    p.add_argument('--smoke', action='store_true', help='IDM only, one pace and one gather row, 1 episode of 300 steps each; fails if\n'
                   'IDM-only traffic collides or stands still')
    a = p.parse_args()
    if traci is None or subprocess.run(['which', 'sumo'], capture_output=True).returncode != 0:
        print('figure_eight_sumo: sumo or its TraCI client is missing (./scripts/install-deps.sh --sumo)',
              file=sys.stderr)
        return 77  # CTest's skip code (tests/sumo/CMakeLists.txt)
    episodes, steps = (1, 300) if a.smoke else (a.episodes, 1500)
    numbers = lambda text: [float(x) for x in text.split(',') if x]
    controllers = [('IDM only', 0.0, None)] + [('pace U = %g m/s' % u, 0.0, u) for u in numbers(a.paces)] + \
                  [('gather %g s, then U = %g m/s' % (t, u), t, u)
                   for t in numbers(a.gathers) for u in numbers(a.gather_paces)]
    if a.smoke:  # one row of each kind
        controllers = [controllers[0], ('pace U = 7 m/s', 0.0, 7.0), ('gather 10 s, then U = 7 m/s', 10.0, 7.0)]
    with tempfile.TemporaryDirectory() as d:
        net = build_network(d)
        routes = os.path.join(d, 'f8.rou.xml')
        jobs = [(net, routes, 1000 + e, t, u, steps) for _, t, u in controllers for e in range(episodes)]
        with multiprocessing.Pool(a.jobs) as pool:
            results = pool.map(episode, jobs)
    print('SUMO %s, %d episodes (seeds 1000 ...) of %d steps per controller' %
          (subprocess.run(['sumo', '--version'], capture_output=True, text=True).stdout.split('\n')[0],
           episodes, steps))
    print('\n| controlled vehicle | episode mean speed (m/s) | last 50 s (m/s) | collisions |\n|---|---|---|---|')
    for k, (name, _, _) in enumerate(controllers):
        rows = results[k * episodes:(k + 1) * episodes]
        print('| %s | %.2f | %.2f | %d |' % (name, sum(r[0] for r in rows) / episodes,
                                           sum(r[1] for r in rows) / episodes, sum(r[2] for r in rows)))
    # The scenario itself must hold: no collision without a controlled vehicle, and traffic moving.
    idm_rows = results[:episodes]
    if any(r[2] for r in idm_rows) or min(r[0] for r in idm_rows) < 1.0:
        print('figure_eight_sumo: IDM-only traffic collided or stood still', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
