#!/usr/bin/env python3
"""Round-trip latency desired angles -> foot target at 120 Hz: leg_dh node vs an rclpy echo.

Both run at once (the node on /leg/..., the numpy echo on /echo/...); rounds alternate
node, echo, node, echo, ... each sending messages/rounds commands at 120 Hz along a smooth
trajectory (benchlib.trajectory: within the node's step, rotation and speed limits).
Latency = receive time in the harness's callback minus the time just before publish (one
process, perf_counter), matched by the stamp; the same split at the DDS layer from the
answers' received/source timestamps (see MEASURES).
Loss = commands without an answer 1 s after the round. The full run is 25,776
messages per implementation (3.58 min at 120 Hz each):

    launch_scripts/netns.sh -- bash -c '. launch_scripts/env.sh && python3 tests/bench/bench_latency.py --messages 25776'

Default is a quick run (2,400 messages each, 4 rounds each).
"""

import argparse
import time

import benchlib as bl

lh = bl.lh

# What each latency is measured to (all from just before the harness publishes):
#   callback: the harness's Python callback ran (what a Python user sees);
#   arrival:  the harness's DDS reader received the answer (the rmw's received_timestamp);
#   in:       the answer was written (its source_timestamp: the node's, or the echo's, clock
#             at publish), i.e. transport in + the implementation's own work;
#   out:      from that write to the harness's DDS arrival (transport out).
MEASURES = ("callback", "arrival", "in", "out")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=2400, help="per implementation")
    ap.add_argument("--rounds", type=int, default=4, help="per implementation")
    ap.add_argument("--rate", type=float, default=120.0)
    ap.add_argument("--json", default=None)
    bl.add_cpus_argument(ap)
    args = ap.parse_args()
    domain, workdir = bl.setup("bench_latency")
    from geometry_msgs.msg import PoseStamped
    from leg_msgs.msg import LegJointAngles

    node = bl.start_node(domain, workdir, cpus=args.node_cpus)
    echo = bl.start_echo(domain)
    h = lh.Harness(domain, collect=("foot_target",))
    try:
        echo_col = lh.Collector(h.tag_target)  # the echo copies the stamp as the node does
        echo_sub = h.node.create_subscription(PoseStamped, "/echo/foot_target", echo_col, lh.qos(1000))
        echo_pub = h.node.create_publisher(LegJointAngles, "/echo/desired_joint_angles", lh.qos(100))
        h.handshake(timeout=20)
        if not lh.wait_until(lambda: echo_pub.get_subscription_count() > 0
                             and echo_sub.get_publisher_count() > 0, 20):
            raise TimeoutError("echo node not matched")
        time.sleep(0.2)
        targets = {
            "leg_dh": {"pub": h.pub["angles"], "col": h.col["foot_target"]},
            "rclpy_echo": {"pub": echo_pub, "col": echo_col},
        }
        per_round = args.messages // args.rounds
        seq = {"leg_dh": 0, "rclpy_echo": 0}
        results = {k: {"rounds": [], "sent": 0, "lost": 0, **{m: [] for m in MEASURES}} for k in targets}
        stamp_base = {"leg_dh": 1000, "rclpy_echo": 500_000}
        for r in range(2 * args.rounds):
            name = "leg_dh" if r % 2 == 0 else "rclpy_echo"
            t = targets[name]
            sent = {}
            start_idx = len(t["col"])
            for _ in bl.paced(per_round, args.rate):
                i = seq[name]
                seq[name] += 1
                stamp = (stamp_base[name] + i) * 1_000_000_000
                m = h.angles_msg(bl.trajectory(i, args.rate), stamp=stamp)
                sent[stamp] = (time.perf_counter_ns(), time.time_ns())
                t["pub"].publish(m)
            t["col"].wait_count(start_idx + per_round, 1.0)
            got = {k: [] for k in MEASURES}
            for recv_ns, (arrived_ns, written_ns), msg in t["col"].snapshot_arrivals(start_idx):
                s = lh.stamp_ns(msg.header.stamp)
                if s in sent:
                    perf_ns, wall_ns = sent.pop(s)
                    got["callback"].append((recv_ns - perf_ns) / 1e6)
                    got["arrival"].append((arrived_ns - wall_ns) / 1e6)
                    got["in"].append((written_ns - wall_ns) / 1e6)
                    got["out"].append((arrived_ns - written_ns) / 1e6)
            res = results[name]
            res["sent"] += per_round
            res["lost"] += len(sent)
            rnd = {"lost": len(sent)}
            for k, v in got.items():
                v.sort()
                res[k].extend(v)
                rnd[k] = {"median_ms": bl.median(v), "p99_ms": bl.percentile(v, 0.99),
                          "max_ms": v[-1] if v else None}
            res["rounds"].append(rnd)
            print(f"round {r + 1}/{2 * args.rounds} {name:>10}: " + ", ".join(
                f"{k} {rnd[k]['median_ms']:.3f}/{rnd[k]['p99_ms']:.3f}" for k in MEASURES)
                + f" ms (median/p99), lost {len(sent)}", flush=True)
        out = {"rate_hz": args.rate, "messages_per_impl": per_round * args.rounds,
               "rounds_per_impl": args.rounds, "measures": MEASURES, "impl": {}}
        rows = []
        for name, res in results.items():
            o = {"sent": res["sent"], "lost": res["lost"], "rounds": res["rounds"]}
            for k in MEASURES:
                v = sorted(res[k])
                meds = [x[k]["median_ms"] for x in res["rounds"]]
                p99s = [x[k]["p99_ms"] for x in res["rounds"]]
                o[k] = {"median_ms": bl.median(v), "p99_ms": bl.percentile(v, 0.99),
                        "max_ms": v[-1] if v else None, "round_medians_ms": [min(meds), max(meds)],
                        "round_p99s_ms": [min(p99s), max(p99s)]}
                rows.append([name, k, res["sent"], res["lost"], f"{o[k]['median_ms']:.3f}",
                             f"{o[k]['p99_ms']:.3f}", f"{o[k]['max_ms']:.3f}",
                             f"{min(meds):.3f}..{max(meds):.3f}", f"{min(p99s):.3f}..{max(p99s):.3f}"])
            out["impl"][name] = o
        ratio = out["impl"]["leg_dh"]["callback"]["median_ms"] / out["impl"]["rclpy_echo"]["callback"]["median_ms"]
        out["median_ratio_leg_dh_over_echo"] = ratio
        print()
        bl.table(rows, ["impl", "measured at", "sent", "lost", "median ms", "p99 ms", "max ms",
                        "round medians", "round p99s"])
        print(f"median ratio leg_dh / rclpy echo (callback): {ratio:.3f} (target: <= 0.75); leg_dh p99 "
              f"{out['impl']['leg_dh']['callback']['p99_ms']:.3f} ms at the callback, "
              f"{out['impl']['leg_dh']['arrival']['p99_ms']:.3f} ms at DDS arrival (target: < 1.5 ms)")
        bl.write_json(args.json or workdir / "latency.json", out)
        return 0 if out["impl"]["leg_dh"]["lost"] == 0 else 1
    finally:
        h.close()
        bl.stop_child(echo)
        rc, _ = node.stop()
        print(f"node exit code {rc}")


if __name__ == "__main__":
    raise SystemExit(main())
