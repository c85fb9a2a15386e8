#!/usr/bin/env python3
"""Generate the demo skeleton motion: MediaPipe Pose world landmarks of a synthetic operator who
T-poses (the recording asks the server to calibrate on it), waves, reaches across the body, claps
and crosses the arms — motions that would make the robot hit itself without collision avoidance.

    python3 clients/make_demo_motion.py [--rate 30] [--out models/reemh/demo_motion.jsonl]

Output: a capstack recording (docs/clients.md, "Recordings"), replayed by clients/replay.py.
Deterministic: the same arguments give the same file. Coordinates: MediaPipe world landmarks,
metres, origin between the hips, x to the image's right (the operator's left: the camera is not
mirrored), y down, z away from the camera (the operator faces it).
"""
import argparse
import json
import math
import os

UPPER, FORE = 0.29, 0.26        # the operator's upper arm and forearm [m]
SHOULDER_Y, SHOULDER_Z = 0.19, 0.50
EPOCH = 1765800000.0            # capture time of the first frame [Unix s]


def norm(v):
    n = math.sqrt(sum(c * c for c in v))
    return [c / n for c in v]


def add(a, b, s=1.0):
    return [x + s * y for x, y in zip(a, b)]


def lerp(a, b, u):
    return [x + (y - x) * u for x, y in zip(a, b)]


def smooth(u):
    u = min(1.0, max(0.0, u))
    return 0.5 - 0.5 * math.cos(math.pi * u)


# Arm postures as (upper-arm direction, forearm direction) in the operator's canonical frame
# (x forward, y to the operator's left, z up), for the LEFT arm; the right arm mirrors y.
REST = ([0.15, 0.15, -1.0], [0.6, 0.05, -1.0])
T_POSE = ([0.0, 1.0, 0.0], [0.0, 1.0, 0.0])
WAVE_OUT = ([0.1, 1.0, 0.1], [0.15, 0.45, 1.0])
WAVE_IN = ([0.1, 1.0, 0.1], [0.15, -0.25, 1.0])
ACROSS = ([1.0, -0.35, -0.25], [0.35, -1.0, 0.1])        # the hand past the other shoulder
FRONT = ([0.7, 0.25, -0.6], [1.0, -0.25, 0.25])          # hands in front of the chest, apart
CLAP = ([0.8, 0.0, -0.55], [1.0, -0.9, 0.25])            # hands meeting at the midline
CROSS = ([0.85, -0.3, -0.5], [0.6, -1.0, 0.2])           # wrists past the midline: arms crossed


def mirror(p):
    return ([p[0][0], -p[0][1], p[0][2]], [p[1][0], -p[1][1], p[1][2]])


def blend(a, b, u):
    u = smooth(u)
    return (norm(lerp(norm(a[0]), norm(b[0]), u)), norm(lerp(norm(a[1]), norm(b[1]), u)))


# The motion: (duration [s], left arm posture at the end, right arm posture at the end); each
# step blends smoothly from the previous postures. Transitions take 1.5-2.5 s so that the robot's
# joint velocity limits (2 rad/s) can follow; the wave and the claps are faster (small motions).
STEPS = [(1.0, T_POSE, T_POSE), (1.5, T_POSE, T_POSE),      # T-pose: calibration at 1.5 s
         (1.5, REST, REST),
         (2.5, REST, WAVE_OUT)]                              # right hand up, then wave at 1.5 Hz
STEPS += [(1 / 3, REST, WAVE_IN if i % 2 == 0 else WAVE_OUT) for i in range(6)]
STEPS += [(2.5, REST, REST), (0.5, REST, REST),
          (1.5, ACROSS, REST), (0.5, ACROSS, REST),          # left hand across to the right
          (2.0, REST, ACROSS), (0.5, REST, ACROSS),          # and the right hand across
          (1.5, FRONT, FRONT)]                               # hands in front, clap at 1.5 Hz
STEPS += [(1 / 3, CLAP if i % 2 == 0 else FRONT, CLAP if i % 2 == 0 else FRONT) for i in range(8)]
STEPS += [(1.5, CROSS, CROSS), (1.0, CROSS, CROSS),          # cross the arms
          (1.5, REST, REST), (1.0, REST, REST)]
DURATION = sum(d for d, _, _ in STEPS)


def segments(t):
    """(left posture, right posture as if it were a left arm) at time t [s]."""
    t0, left, right = 0.0, REST, REST
    for d, l1, r1 in STEPS:
        if t < t0 + d:
            u = (t - t0) / d
            return blend(left, l1, u), blend(right, r1, u)
        t0, left, right = t0 + d, l1, r1
    return left, right




def landmarks(t):
    """The 33 MediaPipe world landmarks at time t, as [x, y, z] in MediaPipe axes."""
    left, right = segments(t)
    right = mirror(right)
    sway = 0.02 * math.sin(0.7 * t)                             # a little torso motion
    c = {}                                                      # canonical points
    c["ls"], c["rs"] = [sway, SHOULDER_Y, SHOULDER_Z], [-sway, -SHOULDER_Y, SHOULDER_Z]
    c["lh"], c["rh"] = [0.0, 0.10, 0.0], [0.0, -0.10, 0.0]
    c["le"] = add(c["ls"], left[0], UPPER)
    c["lw"] = add(c["le"], left[1], FORE)
    c["re"] = add(c["rs"], right[0], UPPER)
    c["rw"] = add(c["re"], right[1], FORE)
    head = [0.0, 0.02 * math.sin(0.5 * t), 0.68]
    pts = [None] * 33
    pts[0] = add(head, [0.10, 0.0, 0.0])                        # nose
    for i, (dy, dx) in enumerate([(0.02, 0.09), (0.035, 0.085), (0.05, 0.08)]):
        pts[1 + i] = add(head, [dx, dy, 0.03])                  # left eye inner, eye, outer
        pts[4 + i] = add(head, [dx, -dy, 0.03])                 # right eye
    pts[7], pts[8] = add(head, [0.0, 0.075, 0.0]), add(head, [0.0, -0.075, 0.0])
    pts[9], pts[10] = add(head, [0.09, 0.025, -0.05]), add(head, [0.09, -0.025, -0.05])
    pts[11], pts[12], pts[13], pts[14] = c["ls"], c["rs"], c["le"], c["re"]
    pts[15], pts[16] = c["lw"], c["rw"]
    for side, (e, w) in enumerate([(c["le"], c["lw"]), (c["re"], c["rw"])]):
        d = norm([b - a for a, b in zip(e, w)])
        for k, off in enumerate([0.08, 0.09, 0.05]):            # pinky, index, thumb
            pts[17 + 2 * k + side] = add(w, d, off)
    pts[23], pts[24] = c["lh"], c["rh"]
    for side, y in enumerate([0.10, -0.10]):
        pts[25 + side] = [0.02, y, -0.45]                       # knees
        pts[27 + side] = [0.0, y, -0.88]                        # ankles
        pts[29 + side] = [-0.05, y, -0.92]                      # heels
        pts[31 + side] = [0.15, y, -0.93]                       # foot index
    # canonical (forward, left, up) -> MediaPipe (x = left, y = -up, z = -forward)
    return [[round(p[1], 3), round(-p[2], 3), round(-p[0], 3)] for p in pts]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rate", type=float, default=30.0, help="frames per second")
    ap.add_argument("--duration", type=float, default=DURATION, help="seconds (the motion ends at rest)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "models", "reemh", "demo_motion.jsonl"))
    args = ap.parse_args()
    n = int(round(args.duration * args.rate))
    with open(args.out, "w") as f:
        f.write(json.dumps({"recording": "capstack", "version": 1, "created": EPOCH,
                            "description": "demo motion (clients/make_demo_motion.py): T-pose, wave, reach across, "
                                           "clap, cross arms; MediaPipe world landmarks at %g Hz" % args.rate}) + "\n")
        calibrated = False
        for i in range(n):
            t = i / args.rate
            msg = {"type": "skeleton_frame", "format": "mediapipe_pose", "stamp": round(EPOCH + t, 4), "points": landmarks(t)}
            f.write(json.dumps({"t": round(t, 4), "msg": msg}, separators=(",", ":")) + "\n")
            if not calibrated and t >= 1.5:
                f.write(json.dumps({"t": round(t, 4), "msg": {"type": "skeleton_calibrate", "mode": "t_pose"}},
                                   separators=(",", ":")) + "\n")
                calibrated = True
    print("wrote %d frames (%.1f s at %g Hz) to %s" % (n, n / args.rate, args.rate, args.out))


if __name__ == "__main__":
    main()
