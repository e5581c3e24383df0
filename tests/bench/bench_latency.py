#!/usr/bin/env python3
"""Round-trip latency desired angles -> foot target at 120 Hz: leg_dh node vs an rclpy echo.

Both run at once (the node on /leg/..., the numpy echo on /echo/...); rounds alternate
node, echo, node, echo, ... each sending messages/rounds commands at 120 Hz along a smooth
trajectory (within the node's step limit). Latency = receive time in the harness's callback
minus the time just before publish (one process, perf_counter), matched by the stamp.
Loss = commands without an answer 1 s after the round. The issue's full run is 25,776
messages per implementation (3.58 min at 120 Hz each):

    launch_scripts/netns.sh -- bash -c '. launch_scripts/env.sh && python3 tests/bench/bench_latency.py --messages 25776'

Default is a quick run (2,400 messages each, 4 rounds each).
"""

import argparse
import time

import benchlib as bl

lh = bl.lh


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=2400, help="per implementation")
    ap.add_argument("--rounds", type=int, default=4, help="per implementation")
    ap.add_argument("--rate", type=float, default=120.0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    domain, workdir = bl.setup("bench_latency")
    from geometry_msgs.msg import PoseStamped
    from leg_msgs.msg import LegJointAngles

    node = bl.start_node(domain, workdir)
    echo = bl.start_echo(domain)
    h = lh.Harness(domain, collect=("foot_target",))
    try:
        echo_col = lh.Collector()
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
        results = {k: {"rounds": [], "lat": [], "sent": 0, "lost": 0} for k in targets}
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
                sent[stamp] = time.perf_counter_ns()
                t["pub"].publish(m)
            t["col"].wait_count(start_idx + per_round, 1.0)
            lat = []
            for recv_ns, msg in t["col"].snapshot(start_idx):
                s = lh.stamp_ns(msg.header.stamp)
                if s in sent:
                    lat.append((recv_ns - sent.pop(s)) / 1e6)
            lat.sort()
            res = results[name]
            res["sent"] += per_round
            res["lost"] += len(sent)
            res["lat"].extend(lat)
            res["rounds"].append({"median_ms": bl.median(lat), "p99_ms": bl.percentile(lat, 0.99),
                                  "max_ms": lat[-1] if lat else None, "lost": len(sent)})
            print(f"round {r + 1}/{2 * args.rounds} {name:>10}: median {bl.median(lat):.3f} ms,"
                  f" p99 {bl.percentile(lat, 0.99):.3f} ms, lost {len(sent)}", flush=True)
        out = {"rate_hz": args.rate, "messages_per_impl": per_round * args.rounds,
               "rounds_per_impl": args.rounds, "impl": {}}
        rows = []
        for name, res in results.items():
            lat = sorted(res["lat"])
            meds = [x["median_ms"] for x in res["rounds"]]
            o = {"median_ms": bl.median(lat), "p99_ms": bl.percentile(lat, 0.99),
                 "max_ms": lat[-1] if lat else None, "sent": res["sent"], "lost": res["lost"],
                 "round_median_min_ms": min(meds), "round_median_max_ms": max(meds),
                 "rounds": res["rounds"]}
            out["impl"][name] = o
            rows.append([name, res["sent"], res["lost"], f"{o['median_ms']:.3f}", f"{o['p99_ms']:.3f}",
                         f"{o['max_ms']:.3f}", f"{min(meds):.3f}..{max(meds):.3f}"])
        ratio = out["impl"]["leg_dh"]["median_ms"] / out["impl"]["rclpy_echo"]["median_ms"]
        out["median_ratio_leg_dh_over_echo"] = ratio
        print()
        bl.table(rows, ["impl", "sent", "lost", "median ms", "p99 ms", "max ms", "round medians ms"])
        print(f"median ratio leg_dh / rclpy echo: {ratio:.3f} (issue: <= 0.75); "
              f"leg_dh p99 {out['impl']['leg_dh']['p99_ms']:.3f} ms (issue: < 1.5 ms)")
        bl.write_json(args.json or workdir / "latency.json", out)
        return 0 if out["impl"]["leg_dh"]["lost"] == 0 else 1
    finally:
        h.close()
        bl.stop_child(echo)
        rc, _ = node.stop()
        print(f"node exit code {rc}")


if __name__ == "__main__":
    raise SystemExit(main())
