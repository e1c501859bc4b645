"""Prints a running flightstack system's position and attitude as it flies, ten lines a
second of simulated time; with --plot, draws the path with matplotlib as it comes.

    python python/examples/live_plot.py [--run RUN-ID] [--topic plant/truth] [--plot]
"""

import argparse
import math

import flightstack


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--run", help="the run id (default: the only running system)")
    p.add_argument("--topic", default="plant/truth", help="plant/truth or estimator/state")
    p.add_argument("--plot", action="store_true", help="plot x-z live (needs matplotlib)")
    a = p.parse_args()
    run = flightstack.attach(a.run)
    print(f"attached to {run.id}: {', '.join(run.topics())}")
    plot = None
    if a.plot:
        import matplotlib.pyplot as plt

        plt.ion()
        fig, ax = plt.subplots()
        (line,) = ax.plot([], [])
        ax.set_xlabel("x [m]")
        ax.set_ylabel("z [m]")
        plot = (plt, ax, line, [], [])
    last = -1
    # Ends one second after the run stops publishing.
    for m in run.iterate(a.topic, timeout_s=1.0):
        t = m.header.sim_time_ns
        if t // 100_000_000 == last:
            continue
        last = t // 100_000_000
        x, y, z = m.pos_g_m
        roll, pitch, yaw = (math.degrees(v) for v in m.euler_rad)
        print(
            f"t {t / 1e9:7.2f} s  pos {x:+.3f} {y:+.3f} {z:+.3f} m  "
            f"roll {roll:+6.1f} pitch {pitch:+6.1f} yaw {yaw:+6.1f} deg"
        )
        if plot:
            plt, ax, line, xs, zs = plot
            xs.append(x)
            zs.append(z)
            line.set_data(xs, zs)
            ax.relim()
            ax.autoscale_view()
            plt.pause(0.001)
    print("the run ended")


if __name__ == "__main__":
    main()
