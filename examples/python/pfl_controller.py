#!/usr/bin/env python3
"""The paper's laws for one area, on the cosim_sdk package (pip install
./python): decentralized PFL (eq. 26) and DiPFL (eqs. 28-29) with the
communication scenarios A, B (heads send the area reference, members
follow it) and C (heads run centralized PFL on their own measured power).
The central controller (centralized and adaptive PFL) needs the plant's
network model and runs in Rust. Same arithmetic as the Rust laws, so a run
with this controller equals the all-Rust run bit for bit (a test checks it).

    cosim external-info --area 2 SCENARIO.toml > info.json
    cosim run SCENARIO.toml --external-controller 2 \\
      --external-command "python3 examples/python/pfl_controller.py --run {run} --info info.json"
"""
import argparse
import sys

import cosim_sdk


class Pfl(cosim_sdk.Controller):
    def __init__(self, info):
        super().__init__(info)
        gens = {g["index"]: g for g in info["generators"]}
        self.law = {g: gens[g]["law"] for g in self.agents}
        self.pm = {g: gens[g]["pm_pu"] for g in self.agents}
        self.members = {g: gens[g]["area_members"] for g in self.agents}
        self.head = {g: gens[g]["head"] for g in self.agents}
        self.gamma, self.dt = info["gamma_per_s"], info["tick_s"]
        self.activate = info["activate_tick"]
        self.heard = {g: {} for g in self.agents}  # heard[to][from] = (sample_tick, omega)
        self.ref = {}
        self.omega_hat = {g: 0.0 for g in self.agents}
        unknown = {l for l in self.law.values()} - {"Off", "Local", "DiPfl", "DiPflFollower", "HeadPfl"}
        if unknown:
            sys.exit(f"laws {sorted(unknown)} need the central controller: run them in Rust")

    def receive(self, link, r):
        route = self.links[link]
        if route["route"] == "sensor_to_agent" and r.kind == cosim_sdk.KIND_MEASUREMENT:
            slot = self.heard[route["to"]]
            old = slot.get(r.generator)
            if old is None or old[0] < r.sample_tick:
                slot[r.generator] = (r.sample_tick, r.f[1])
        elif route["route"] == "head_to_member" and r.kind == cosim_sdk.KIND_REFERENCE:
            self.ref[route["to"]] = r.f[0]

    def inputs(self, k, local, u):
        for g in self.agents:
            dw = local[g][0] - 1.0
            law = self.law[g]
            if k < self.activate or law == "Off":
                u[g] = 0.0
            elif law == "Local":
                u[g] = -self.alpha[g] * dw
            elif law == "DiPfl":
                s, n = dw, 1.0
                for o in self.members[g]:
                    if o != g and o in self.heard[g]:
                        s += self.heard[g][o][1] - 1.0
                        n += 1.0
                self.omega_hat[g] = self.omega_hat[g] + self.dt * self.gamma * (0.0 - s / n)
                u[g] = -self.alpha[g] * (dw - self.omega_hat[g])
            elif law == "HeadPfl":
                u[g] = -(self.pm[g] - local[g][1]) - self.alpha[g] * dw
            else:  # DiPflFollower
                u[g] = -self.alpha[g] * (dw - self.ref.get(g, 0.0))

    def references(self, k):
        out = []
        for l in sorted(self.links):
            route = self.links[l]
            if route["route"] == "head_to_member":
                head = self.head.get(route["to"])
                if head in self.agents:
                    out.append((l, k, self.omega_hat[head]))
        return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--run", required=True)
    ap.add_argument("--info", required=True, help="output of `cosim external-info`")
    ap.add_argument("--timeout-s", type=float, default=10.0)
    args = ap.parse_args()
    try:
        times = cosim_sdk.join(args.run, cosim_sdk.load_info(args.info), Pfl, args.timeout_s)
    except cosim_sdk.RunError as e:
        sys.exit(f"pfl_controller: {e}")
    times.sort()
    if times:
        print(f"compute p50 {times[len(times) // 2] * 1e6:.1f} us, p99 {times[int(len(times) * 0.99)] * 1e6:.1f} us")


if __name__ == "__main__":
    main()
