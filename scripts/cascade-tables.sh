#!/usr/bin/env bash
# Writes docs/cascade-tables.md: the current-loop and speed-loop tables of the
# shipped cascades (rig/campaigns/pmsm-cascade.json; pmfsm-load.json, seed 1
# Fig. 17 with the DC load machine out and in), identified values beside the
# truth, every design with its achieved margin and its predicted and measured
# step, seed 2's designs beside them. Runs `rig tune --in-process` (no bus:
# the same plant and firmware code, deterministic for the presets' seeds), so
# the file is the same on every run; the test cascade_tables_reproduce checks
# that the committed one is. OUT=F writes elsewhere.
set -euo pipefail
cd "$(dirname "$(readlink -f "$0")")/.."
RIG=${RIG:-build/bin/rig}
[ -x "$RIG" ] || { echo "error: $RIG not found: run ./rig.sh build first" >&2; exit 1; }
out=${OUT:-docs/cascade-tables.md}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for request in pmsm-cascade pmfsm-load; do
  "$RIG" tune --request "rig/campaigns/$request.json" --in-process --log-level warn > "$tmp/$request.json"
done
python3 - "$tmp" > "$out" <<'PY'
import json, math, sys

tmp = sys.argv[1]

def g(x, digits=4):
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    return f"{x:.{digits}g}"

def row(*cells):
    print("| " + " | ".join(cells) + " |")

def header(*cells):
    row(*cells)
    row(*["---"] * len(cells))

UNITS = {
    "current": {"p": "A/V", "kp": "V/A", "ki": "V/(A·s)"},
    "speed": {"p": "(rad/s)/A", "kp": "A·s/rad", "ki": "A/rad"},
}

def stage_title(s):
    if s["loop"] != "speed":
        return s["loop"]
    return "speed, load " + ("in" if s.get("load_connected") else "out")

print("# The cascade's tables, identified beside the truth")
print()
print("Written by `scripts/cascade-tables.sh` from `rig tune --request rig/campaigns/<request>.json --in-process`;")
print("do not edit by hand (the test `cascade_tables_reproduce` checks that this file is what the command writes).")
print("In-process runs the same plant and firmware code as over the bus, with the presets' sensor noise,")
print("offsets and gain errors on ([cascade.md](cascade.md), \"In-process\"). \"True\" is the ground truth:")
print("the exact sampled loop of the firmware's Tustin PI (current loops), the speed loop's model built from")
print("the preset's parameters and the controller's acknowledged settings (speed loop); never used to tune.")
print("Overshoot: predicted on the true loop, measured by a step on the rig. Seed 2: predicted on the first-order")
print("model fitted to the identified points (what the tuner knows).")

for request in ["pmsm-cascade", "pmfsm-load"]:
    d = json.load(open(f"{tmp}/{request}.json"))
    preset = d["request"].get("preset", "")
    print()
    print(f"## {request} ({preset}): {d['status']}")
    prep = d.get("preparation", [])
    if prep:
        print()
        print("### Preparation: the controller's calibration beside the truth")
        print()
        header("step", "controller's offset", "true", "error")
        for p in prep:
            if "current_offsets" in p:
                c = p["current_offsets"]
                for k, phase in enumerate("abc"):
                    err = c["offset_a"][k] - c["truth_a"][k] if c.get("truth_a") else None
                    row(f"current sensor {phase} [mA]", g(1e3 * c["offset_a"][k]),
                        g(1e3 * c["truth_a"][k]) if c.get("truth_a") else "—", g(1e3 * err) if err is not None else "—")
            if "resolver_alignment" in p:
                a = p["resolver_alignment"]
                row(f"resolver at {g(a['current_a'])} A [mrad]", g(1e3 * a["offset_rad"]),
                    g(1e3 * a["truth_rad"]) if a.get("truth_rad") is not None else "—",
                    g(1e3 * a["error_rad"]) if a.get("error_rad") is not None else "—")
    for s in d["stages"]:
        u = UNITS["speed" if s["loop"] == "speed" else "current"]
        print()
        print(f"### {stage_title(s)}")
        print()
        m = s.get("model")
        if m:
            print(f"Fitted model K e^(−hs)/(s + p): K = {g(m['k'])}, p = {g(m['p'])} 1/s, "
                  f"h = {g(m['dead_time_s'] * 1e3)} ms (rms error {g(100 * m['rms_rel_error'], 2)} % over {m['points']} points).")
        if s["loop"] == "speed":
            op = next((p["operating_point"] for p in s["points"] if p.get("operating_point")), None)
            if op:
                print(f"Operating point: ω_0 = {g(op['speed_rad_s'])} rad/s; true J = {g(op['inertia_kgm2'])} kg·m², "
                      f"B_eq = {g(op['b_eq_nms'])} N·m·s, i_q0 = {g(op['iq0_a_true'])} A "
                      f"(measured {g(op.get('iq0_a_measured'))} A); inner loop K_p = {g(s['inner_kp'])} V/A, "
                      f"K_i = {g(s['inner_ki'])} V/(A·s).")
        print()
        header("τ [samples]", "period [samples]", "ω [rad/s]", f"\\|P\\| identified [{u['p']}]", "∠P identified [rad]",
               f"\\|P\\| true [{u['p']}]", "∠P true [rad]", "\\|P\\| error [%]", "∠P error [rad]")
        for p in s["points"]:
            f, t = p.get("fourier"), p.get("truth")
            if not f:
                row(g(p["delay_samples"]), "—", "—", "—", "—", "—", "—", "—", p.get("status", ""))
                continue
            err_m = 100 * (f["magnitude"] / t["magnitude"] - 1) if t else None
            err_p = f["phase"] - t["phase"] if t else None
            row(g(p["delay_samples"]), g(p["period_samples"]), g(p["omega_rad_s"]), g(f["magnitude"]), g(f["phase"]),
                g(t["magnitude"]) if t else "—", g(t["phase"]) if t else "—", g(err_m, 2), g(err_p, 2))
        print()
        header("τ [samples]", "φm asked [deg]", f"K_p [{u['kp']}]", f"K_i [{u['ki']}]", "φm achieved [deg]",
               "overshoot predicted [%]", "overshoot measured [%]", "rise measured [ms]")
        for p in s["points"]:
            for x in p.get("designs", []):
                if "kp" not in x:
                    row(g(p["delay_samples"]), g(x["phase_margin_deg"]), "—", "—", "—", "—", "—", x.get("status", ""))
                    continue
                v = x.get("validation", {})
                row(g(p["delay_samples"]), g(x["phase_margin_deg"]), g(x["kp"]), g(x["ki"]),
                    g(x.get("achieved_phase_margin_deg")), g(x.get("predicted", {}).get("overshoot_pct")),
                    g(v.get("overshoot_pct")), g(v["rise_time_s"] * 1e3) if v.get("rise_time_s") is not None else "—")
        if s.get("pole_placement"):
            print()
            print("Seed 2 (Lambert-W pole placement on the fitted model), stepped on the rig:")
            print()
            header("ζ", "ω_n [rad/s]", f"K_p [{u['kp']}]", f"K_i [{u['ki']}]", "φm achieved [deg]",
                   "overshoot model [%]", "overshoot true [%]", "overshoot measured [%]")
            for x in s["pole_placement"]:
                if "failure" in x:
                    row(g(x["zeta"]), g(x.get("omega_n_rad_s")), "—", "—", "—", "—", "—", x["failure"])
                    continue
                row(g(x["zeta"]), g(x["omega_n_rad_s"]), g(x["kp"]), g(x["ki"]), g(x.get("achieved_phase_margin_deg")),
                    g(x["model_predicted"]["overshoot_pct"]), g(x.get("predicted", {}).get("overshoot_pct")),
                    g(x.get("validation", {}).get("overshoot_pct")))
        c = s.get("chosen")
        if c:
            print()
            print(f"Chosen ({d['select']['rule'] if 'select' in d else 'rule'}): τ = {c['delay_samples']}, "
                  f"φm = {g(c['phase_margin_deg'])}°, K_p = {g(c['kp'])} {u['kp']}, K_i = {g(c['ki'])} {u['ki']}: "
                  f"{c['reason']}.")

    speeds = [s for s in d["stages"] if s["loop"] == "speed"]
    if len(speeds) == 2:
        print()
        print("### Load out against load in (seed 1 Fig. 17)")
        print()
        header("load", "J [kg·m²]", "B_eq [N·m·s]", "period at τ = " + str(speeds[0]["points"][0]["delay_samples"]) + " [samples]",
               "chosen K_p [A·s/rad]", "chosen K_i [A/rad]")
        for s in speeds:
            op = next((p["operating_point"] for p in s["points"] if p.get("operating_point")), {})
            c = s.get("chosen", {})
            row("in" if s.get("load_connected") else "out", g(op.get("inertia_kgm2")), g(op.get("b_eq_nms")),
                g(s["points"][0].get("period_samples")), g(c.get("kp")), g(c.get("ki")))
PY
echo "wrote $out" >&2
