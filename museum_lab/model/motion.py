"""How robots and targets move: start positions, the targets' legs, doors and wall reflection,
the walls' and obstacles' repulsion on a robot, and a robot's step along its force.

Written once for the reference (Python lists, an object with list attributes for the targets)
and the engine (arrays and a named tuple of arrays), which compiles this same source.
"""

from __future__ import annotations

import math

from ..config.schema import Kinematics, Legs, SpeedLaw, TargetKind, TimeDistribution
from .params import F, I, Where
from .rules import repulsion, rim_normal
from .stream import duration, free_point, u01

NEVER = 1 << 62  # the life end of targets that do not use doors
TWO_PI = 2.0 * math.pi


def wrap(a: float) -> float:
    """An angle in (-pi, pi]."""
    while a > math.pi:
        a -= TWO_PI
    while a <= -math.pi:
        a += TWO_PI
    return a


def place_robots(ip, starts, L: float, obstacles, rng, x, y, th) -> None:
    """Robots at the configured starts, or uniformly at random outside the obstacles; a
    differential-drive robot also gets a uniform heading."""
    for i in range(len(x)):
        if len(starts) > 0:
            x[i], y[i] = starts[i, 0], starts[i, 1]
        else:
            x[i], y[i] = free_point(rng, L, obstacles)
        if ip[I.KINEMATICS] == Kinematics.differential:
            th[i] = wrap(TWO_PI * u01(rng))


def leg_to(j, wx, wy, now, speed, tx, ty, tvx, tvy, leg_end) -> None:
    """Target j walks straight to (wx, wy) at `speed`, arriving after ceil(distance / speed) steps."""
    dx, dy = wx - tx[j], wy - ty[j]
    d = math.sqrt(dx * dx + dy * dy)
    n = 1
    if d > 0.0:
        tvx[j] = speed * dx / d
        tvy[j] = speed * dy / d
        n = int(math.ceil(d / speed))
    else:
        tvx[j] = 0.0
        tvy[j] = 0.0
    leg_end[j] = now + max(1, n)


def new_leg(j, now, fp, ip, rng, obstacles, tx, ty, tvx, tvy, leg_end) -> None:
    """With probability `preference` a leg to a uniform point of the preferred area, else (legs =
    waypoint) to a uniform free point of the arena, or (legs = heading) a random heading kept for
    an exponential time (Poisson heading changes at the turn rate)."""
    if u01(rng) < fp[F.PREF]:
        wx = fp[F.PX0] + u01(rng) * (fp[F.PX1] - fp[F.PX0])
        wy = fp[F.PY0] + u01(rng) * (fp[F.PY1] - fp[F.PY0])
        leg_to(j, wx, wy, now, fp[F.TSPEED], tx, ty, tvx, tvy, leg_end)
    elif ip[I.LEGS] == Legs.waypoint:
        wx, wy = free_point(rng, fp[F.SIZE], obstacles)
        leg_to(j, wx, wy, now, fp[F.TSPEED], tx, ty, tvx, tvy, leg_end)
    else:
        theta = TWO_PI * u01(rng)
        tvx[j] = fp[F.TSPEED] * math.cos(theta)
        tvy[j] = fp[F.TSPEED] * math.sin(theta)
        n = int(math.ceil(-math.log(1.0 - u01(rng)) / fp[F.TURN]))
        leg_end[j] = now + max(1, n)


def place_targets(fp, ip, obstacles, rng, tgt) -> None:
    """Door targets start outside, entering within the first mean absence; the others start
    inside at uniform free points, on a first leg."""
    now = 0 * ip[I.STEPS]  # an int64 in the engine, not a literal that would compile new_leg twice
    for j in range(len(tgt.x)):
        if ip[I.DOORS_ON] == TargetKind.doors:
            tgt.life_end[j] = int(math.ceil(u01(rng) * fp[F.ABSENCE]))
        else:
            tgt.x[j], tgt.y[j] = free_point(rng, fp[F.SIZE], obstacles)
            tgt.state[j] = Where.INSIDE
            tgt.life_end[j] = NEVER
            new_leg(j, now, fp, ip, rng, obstacles, tgt.x, tgt.y, tgt.vx, tgt.vy, tgt.leg_end)


def move_targets(now, fp, ip, doors, obstacles, rng, tgt) -> None:
    """One step of every target: enter through a random door when the absence is over; move,
    reflecting off walls and obstacle rims; walk to a random door when the stay is over; leave on
    reaching it; otherwise, when a leg ends, pause (with probability pause_prob, for an
    exponential time: visitors stop at exhibits) or start a new leg."""
    L = fp[F.SIZE]
    tx, ty, tvx, tvy, state = tgt.x, tgt.y, tgt.vx, tgt.vy, tgt.state
    for j in range(len(tx)):
        if state[j] == Where.OUTSIDE:
            if now >= tgt.life_end[j]:
                k = int(u01(rng) * len(doors))
                tx[j] = doors[k, 0]
                ty[j] = doors[k, 1]
                state[j] = Where.INSIDE
                tgt.life_end[j] = now + duration(rng, fp[F.STAY], ip[I.TIMEDIST], fp[F.SPREAD])
                new_leg(j, now, fp, ip, rng, obstacles, tx, ty, tvx, tvy, tgt.leg_end)
            continue
        x, y = tx[j] + tvx[j], ty[j] + tvy[j]
        if x < 0.0:
            x, tvx[j] = -x, -tvx[j]
        elif x > L:
            x, tvx[j] = 2.0 * L - x, -tvx[j]
        if y < 0.0:
            y, tvy[j] = -y, -tvy[j]
        elif y > L:
            y, tvy[j] = 2.0 * L - y, -tvy[j]
        for o in range(len(obstacles)):
            ox, oy, orad = obstacles[o, 0], obstacles[o, 1], obstacles[o, 2]
            nx, ny = rim_normal(x, y, ox, oy, orad)
            if nx != 0.0 or ny != 0.0:
                x, y = ox + nx * orad, oy + ny * orad
                vdot = tvx[j] * nx + tvy[j] * ny
                if vdot < 0.0:
                    tvx[j] = tvx[j] - 2.0 * vdot * nx
                    tvy[j] = tvy[j] - 2.0 * vdot * ny
        tx[j], ty[j] = x, y
        if state[j] == Where.INSIDE and now >= tgt.life_end[j]:
            k = int(u01(rng) * len(doors))
            leg_to(j, doors[k, 0], doors[k, 1], now, fp[F.TSPEED], tx, ty, tvx, tvy, tgt.leg_end)
            state[j] = Where.EXITING
            tgt.paused[j] = 0
        elif now >= tgt.leg_end[j]:
            if state[j] == Where.EXITING:
                state[j] = Where.OUTSIDE
                tgt.life_end[j] = now + duration(rng, fp[F.ABSENCE], ip[I.TIMEDIST], fp[F.SPREAD])
            elif tgt.paused[j] == 0 and fp[F.PAUSE_PROB] > 0.0 and u01(rng) < fp[F.PAUSE_PROB]:
                tgt.paused[j] = 1
                tvx[j], tvy[j] = 0.0, 0.0
                # 0 * ip[...] +: an int64 like the other calls' distribution, not an enum member
                # that would compile duration a second time.
                exponential = 0 * ip[I.TIMEDIST] + TimeDistribution.exponential
                tgt.leg_end[j] = now + duration(rng, fp[F.PAUSE_MEAN], exponential, 0.0)
            else:
                tgt.paused[j] = 0
                new_leg(j, now, fp, ip, rng, obstacles, tx, ty, tvx, tvy, tgt.leg_end)


def boundary_force(x, y, fx, fy, rr1, rr2, L, obstacles):
    """(fx, fy) plus the repulsion (Fig. 1b) of the four walls and of the obstacles' rims."""
    fx += repulsion(x, rr1, rr2)
    fx -= repulsion(L - x, rr1, rr2)
    fy += repulsion(y, rr1, rr2)
    fy -= repulsion(L - y, rr1, rr2)
    for o in range(len(obstacles)):
        ox, oy, orad = obstacles[o, 0], obstacles[o, 1], obstacles[o, 2]
        dx, dy = x - ox, y - oy
        dc = math.sqrt(dx * dx + dy * dy)
        if dc > 0.0 and dc - orad < rr2:
            r = repulsion(dc - orad, rr1, rr2)
            fx += r * dx / dc
            fy += r * dy / dc
    return fx, fy


def step_robot(x, y, th, fx, fy, ip, fp, obstacles):
    """One step along the force (x, y, heading th): at v_max * min(1, |F|) (speed_law =
    proportional) or v_max (constant); holonomic robots move along F, differential-drive robots
    first turn towards F by at most turn_rate_max and drive forward at that speed times
    max(0, cos(angle between F and the new heading)). Kept in the arena and out of obstacles."""
    mag = math.sqrt(fx * fx + fy * fy)
    if mag > 0.0:
        speed = fp[F.VMAX]
        if ip[I.SPEED_LAW] == SpeedLaw.proportional:
            speed = speed * (mag if mag < 1.0 else 1.0)
        if ip[I.KINEMATICS] == Kinematics.holonomic:
            s = speed / mag
            x, y = x + fx * s, y + fy * s
        else:
            phi = math.atan2(fy, fx)
            turn = wrap(phi - th)
            turn = min(fp[F.TURN_MAX], max(-fp[F.TURN_MAX], turn))
            th = wrap(th + turn)
            v = speed * max(0.0, math.cos(phi - th))
            x, y = x + v * math.cos(th), y + v * math.sin(th)
        L = fp[F.SIZE]
        x = 0.0 if x < 0.0 else (L if x > L else x)
        y = 0.0 if y < 0.0 else (L if y > L else y)
        for o in range(len(obstacles)):
            ox, oy, orad = obstacles[o, 0], obstacles[o, 1], obstacles[o, 2]
            nx, ny = rim_normal(x, y, ox, oy, orad)
            if nx != 0.0 or ny != 0.0:
                x, y = ox + nx * orad, oy + ny * orad
    return x, y, th


def walk(t, i, fp, rng, x, y, hx, hy, next_select) -> None:
    """The random-walk search (search_policy.baseline = walk), like the targets' motion: a new
    uniform heading at Poisson times, reflected off a wall the robot is within Rr1 of and heading
    into."""
    if t >= next_select[i]:
        theta = TWO_PI * u01(rng)
        hx[i], hy[i] = math.cos(theta), math.sin(theta)
        next_select[i] = t + max(1, int(math.ceil(-math.log(1.0 - u01(rng)) / fp[F.WALK_TURN])))
    near, L = fp[F.RR1], fp[F.SIZE]
    if (x < near and hx[i] < 0.0) or (x > L - near and hx[i] > 0.0):
        hx[i] = -hx[i]
    if (y < near and hy[i] < 0.0) or (y > L - near and hy[i] > 0.0):
        hy[i] = -hy[i]
