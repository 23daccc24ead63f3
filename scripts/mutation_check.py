"""Mutation check: do the tests catch deliberate mistakes in the physics?

Copies ``src/mhpsim`` to a temporary directory, applies one textual mutation at a time
(in the engine, and where noted in the oracle too, so that a test comparing the two
cannot see it), runs the named tests against the copy and reports whether they fail
(caught) or pass (missed).  Run from the repository root:

    python scripts/mutation_check.py            # every mutation (a few minutes)
    python scripts/mutation_check.py gyro-both  # one

docs/model.md "Checks" lists the mutations and the tests that catch them.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
K, D, P = "engine/kernels.py", "physics/dynamics.py", "engine/plan.py"
G, O, S = "model/goal.py", "engine/oracle.py", "engine/stateful.py"

#: name -> ([(file, old, new), ...], tests that must fail)
MUTATIONS = {
    "gyro-both": ([(K, "g0 = t0 - (w1 * iw2 - w2 * iw1)", "g0 = t0 + (w1 * iw2 - w2 * iw1)"),
                   (K, "g1 = t1 - (w2 * iw0 - w0 * iw2)", "g1 = t1 + (w2 * iw0 - w0 * iw2)"),
                   (K, "g2 = t2 - (w0 * iw1 - w1 * iw0)", "g2 = t2 + (w0 * iw1 - w1 * iw0)"),
                   (D, "torque - rot.cross(w, rot.apply_const(I, w))", "torque + rot.cross(w, rot.apply_const(I, w))")],
                  ["tests/test_invariants.py::test_free_rotation_conserves_world_angular_momentum_and_energy"]),
    "drag-sign": ([(P, "dcoef=float(-0.5 * RHO", "dcoef=float(0.5 * RHO")],
                  ["tests/test_invariants.py::test_terminal_speed"]),
    "half-angle": ([(K, "        hh = 0.5 * h\n        b1, b2, b3 = hh * nw0, hh * nw1, hh * nw2",
                     "        hh = 1.0 * h\n        b1, b2, b3 = hh * nw0, hh * nw1, hh * nw2")],
                   ["tests/test_invariants.py::test_tumbling_box_follows_the_oracle_integrator"]),
    "drag-lever-arm": ([(K, "ra * t00, ra * ra * t00, ra * t10, ra * t01,", "0.5 * ra * t00, ra * ra * t00, ra * t10, ra * t01,")],
                       ["tests/test_engine.py::test_closed_form_drag_equals_face_by_face"]),
    "occlusion-off": ([(K, "    if vis == BLOCKED:\n        cl = sense.mod_class[m]",
                        "    if False:\n        cl = sense.mod_class[m]")],
                      ["tests/test_sensing.py::test_nonconvex_readings_equal_bruteforce"]),
    "wired-and": ([(K, "                lines |= ctl.line_table[tab_cls_idx[code, k]]",
                    "                lines &= ctl.line_table[tab_cls_idx[code, k]]")],
                  ["tests/test_engine.py::test_noise_free_and_actuation_noise_trials_identical_to_oracle"]),
    "walk-turn-both": ([(G, "self.turn * math.sqrt((dim - 1) * dt)", "self.turn * math.sqrt(dim * dt)")],
                       ["tests/test_goal_motion.py::test_random_walk_speed_isotropy_and_heading_decorrelation"]),
    "circle-sense-both": ([(K, "ca, sa = math.cos(a) - 1.0, math.sin(a)", "ca, sa = math.cos(a) - 1.0, -math.sin(a)"),
                           (O, "np.sin(a) * e2", "-np.sin(a) * e2")],
                          ["tests/test_goal_motion.py::test_goal_path_follows_its_closed_forms"]),
    "face1-off-plane": ([(K, "if abs(u - ia) * s > tol or", "if abs(u - ia) * s > 0.5 * s or")],
                        ["tests/test_goal_motion.py::test_face1_rule_agrees_with_contact_faces"]),
    "held-values-one": ([(K, "return int(mix(key_s + np.uint64(n + 1 + j) * _GOLDEN) >> _U11) & e", "return e")],
                        ["tests/test_noise_models.py::test_one_step_distribution_matches_the_oracle"]),
    "flip-as-replace": ([(K, "    if model == FLIP:\n        return cur ^ np.int64(a != 0)",
                          "    if False:\n        return cur ^ np.int64(a != 0)")],
                        ["tests/test_noise_models.py::test_actuation_noise_models_give_the_oracle_trials"]),
    "int-sums-swap": ([(K, "s3 + np.int64(c * face_int[3, f]), s4 + np.int64(c * face_int[4, f])",
                        "s3 + np.int64(c * face_int[4, f]), s4 + np.int64(c * face_int[3, f])")],
                      ["tests/test_engine.py::test_noise_free_and_actuation_noise_trials_identical_to_oracle"]),
    "meets-narrow": ([("engine/visibility.py", "    return lo <= hi\n", "    return lo < hi - 0.1\n")],
                     ["tests/test_visibility.py::test_table_verdicts_agree_with_the_traversal"]),
    "alias-threshold": ([(K, "x[j] = np.int64(v >> sh if (v & low) < (w >> b) else w & am)",
                          "x[j] = np.int64(v >> sh if (v & low) <= (w >> b) else w & am)")],
                        ["tests/test_noise_models.py::test_alias_words_draw_each_mask_with_its_probability_exactly"]),
    "word-literal-sign": ([("engine/stateful.py", "        term[w] &= row[w] ^ neg", "        term[w] &= row[w]")],
                          ["tests/test_noise_models.py::test_held_draws_made_once_give_the_same_trials"]),
    "column-block-tail": ([(K, "    while base < hi:\n        end = min(base + np.uint64(64), hi)",
                            "    while base + np.uint64(64) <= hi:\n        end = min(base + np.uint64(64), hi)")],
                          ["tests/test_physics.py::test_column_drag_equals_the_faces"]),
    "witness-word": ([(K, "np.int64((u >> np.uint64(CELL_BITS)) & mask)", "np.int64((u >> np.uint64(CELL_BITS + 1)) & mask)")],
                     ["tests/test_visibility.py::test_the_witness_slab_test_reads_its_cell_back_from_the_cell_word"]),
    "face-depth": ([(K, "    z = sg * (gax - pz)\n", "    z = sg * (gax - pz) - 0.5\n")],
                   ["tests/test_sensing.py::test_nonconvex_readings_equal_bruteforce",
                    "tests/test_sensing.py::test_box_minus_corner_and_random_polycube"]),
    "held-masks-stale": ([(K, "    if work.held_key[0] != key_s or work.held_key[1] == 0:\n        sensor_masks(",
                           "    if work.held_key[1] == 0:\n        sensor_masks(")],
                         ["tests/test_noise_models.py::test_held_draws_made_once_give_the_same_trials"]),
    "held-words-stale": ([(S, "        if sw.wmemo[1] != 1 or sw.wmemo[2] != np.int64(key_s):",
                           "        if sw.wmemo[2] == -1:")],
                         ["tests/test_noise_models.py::test_held_draws_made_once_give_the_same_trials"]),
}


def run(name: str) -> bool:
    edits, tests = MUTATIONS[name]
    with tempfile.TemporaryDirectory() as tmp:
        pkg = Path(tmp) / "mhpsim"
        shutil.copytree(ROOT / "src" / "mhpsim", pkg, ignore=shutil.ignore_patterns("__pycache__"))
        for rel, old, new in edits:
            f = pkg / rel
            text = f.read_text()
            if old not in text:
                raise SystemExit(f"mutation {name}: {old!r} not found in {rel}")
            f.write_text(text.replace(old, new))
        env = {**os.environ, "PYTHONPATH": tmp, "NUMBA_CACHE_DIR": str(Path(tmp) / "numba-cache")}
        res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests],
                             cwd=ROOT, env=env, capture_output=True, text=True)
        caught = res.returncode != 0
        print(f"{name:16s} {'caught' if caught else 'MISSED'} by {', '.join(tests)}")
        return caught


if __name__ == "__main__":
    names = sys.argv[1:] or list(MUTATIONS)
    bad = [n for n in names if n not in MUTATIONS]
    if bad:
        raise SystemExit(f"unknown mutation {bad[0]!r} (known: {', '.join(MUTATIONS)})")
    missed = [n for n in names if not run(n)]
    sys.exit(1 if missed else 0)
