"""The engine's inputs: named structures built once per (robot, controller, params).

:func:`plan` turns a robot, a controller and trial parameters into the namedtuples
that :mod:`mhpsim.engine.kernels` reads.  Shapes use N modules, F actuated outer faces
(faces 1..2*dim that are not joined, in ``Robot.ext_active`` order), nf = 2*dim
faces per module, K contact classes, M lines, R plane-rank codes.

Goal sensing without per-module work
------------------------------------
A module face i reads the goal iff it is not joined, the goal is strictly in front
of its plane (g . n_i > s_i . n_i) and the sight line is not blocked.  The planes of
direction i take few distinct offsets (a box: one), so the half-space test of every
face of direction i follows from one number, the *rank* of the goal among them.
Modules with the same contact code and the same plane of each outer face form a
*contact class*: all its modules read the same bits whenever no sight line is
blocked.  Faces that can be occluded at all (some cell of the robot lies strictly in
front of their plane; a box has none) are traced one by one; a module with a blocked
face becomes an exception with its own inputs.  When the number of rank codes is
small (a box: 2^nf), the class evaluation is tabulated for every code once, by the
same compiled function the general case calls.
"""
from __future__ import annotations

import functools
import math
import os
from collections import namedtuple
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from mhpsim.controllers.boolean import MAX_LINES
from mhpsim.engine.rng import GOLDEN
from mhpsim.engine.visibility import visibility_tables
from mhpsim.errors import MhpsimError
from mhpsim.memo import remember
from mhpsim.model.robot import FACE_AXIS, FACE_SIGN, RHO, Robot
from mhpsim.physics.actuation import face_wrenches
from mhpsim.physics.dynamics import auto_substeps
from mhpsim.physics.sensing import face_offsets

#: slots of the cache of class pump sums by (rank code, lines) (``Work.pump_key``; a power of two)
PUMP_SLOTS = 64

#: Largest table the noise-free class evaluation is tabulated into (entries).
MAX_TABLE = 1 << 18

Body = namedtuple("Body", "dim inv_mass inertia inertia_inv nsub h dt n_steps goal goal_radius quasi_static")
Body.__doc__ = """Rigid body and time: inertia (3, 3), inertia_inv (3, 3), goal (3,) world frame, cm."""

Motion = namedtuple("Motion", "kind speed direction random_direction radius omega e1 e2 cos_turn sin_turn waypoints")
Motion.__doc__ = """How the goal moves (:mod:`mhpsim.model.goal`): kind (0 static, 1 linear, 2 circle,
3 random walk, 4 waypoints); speed cm/s; direction (3,) unit (linear; unused when random_direction);
radius cm, omega rad/s, e1, e2 (3,) the circle's plane axes; cos_turn, sin_turn: the random walk's
turn per step; waypoints (W, 3) cm."""

Drag = namedtuple("Drag", "rects pre cols col_ptr col_geo col_direct dcoef")
Drag.__doc__ = """Outer faces as rectangles: rects (R, 12) (column 8: 1 / spacing, 11: twin), pre (R, 2, 4, nmax + 1);
and (non-box robots) the faces of small rectangles by column (:func:`drag_columns`), grouped by direction
0..5 from col_ptr (7,): cols (31, C) per column its p and q (rows 0, 1), its 19 integer moments
(rows 2..20, :data:`COLUMN_MOMENTS`, exact in floating point) and its ten moments about the centre of mass
(rows 21..30); col_geo (6, 7) per direction max |p|, max |q|, the shift (h, dx, dy, dz) and 1 where the
opposite direction has the same columns in the same order; col_direct: 1 when
the kernel sums the columns one by one at every evaluation (at most :data:`DIRECT_COLUMNS` of them), 0 when
it keeps the sums of the columns with u.n > 0 per direction; dcoef = -rho c_d A / 2.  (Few arrays: a call
passes every word of every array it is given, docs/performance.md "Calls".)"""
Geometry = namedtuple("Geometry", "is_box grid com_lattice module_size lo hi outer_cells")
Geometry.__doc__ = """grid (a1, a2, a3) bool occupancy; com_lattice (3,); lo, hi (3,) bounding box
(body frame, cm); outer_cells (N_out, 3) int cells with an outer face."""

Sense = namedtuple("Sense", "nf planes n_planes rank_stride cls_code cls_plane cls_count mod_class occ_mod "
                            "occ_face cells occ_bins occ_sure occ_far occ_depth occ_geo occ_ptr mod_occ_ptr mod_occ cls_occ_ptr "
                            "cls_occ_mod cls_free")
Sense.__doc__ = """planes (nf, P) sorted offsets per direction (padded with +inf); n_planes (nf,);
rank_stride (nf,) mixed-radix strides; cls_code (K,) contact codes; cls_plane (K, nf) plane
index of each class face (2^30 where joined); cls_count (K,); mod_class (N,); occ_mod, occ_face
(O,) the occludable faces; cells (N, 3); occ_bins (O, visibility.words(B)) uint64: the directions
in which each occludable face might be blocked, occ_sure (O, words(B)) uint64 those in which it surely is
beyond some depth, occ_far (O,) a depth beyond which it is in every sure one, occ_depth (O, B^2) float32
(B bins per axis, visibility.BIN_CHOICES) the depth beyond which it surely is, per bin
(:mod:`mhpsim.engine.visibility`); occ_geo (O, 3) each face's plane coordinate along its
axis a and its centre on axes (a + 1) % 3, (a + 2) % 3 (lattice units); occ_ptr (nf + 1,) where each
direction's faces start (they come grouped by direction); mod_occ_ptr (N + 1,), mod_occ (O,) (CSR: each
module's occludable faces); cls_occ_ptr (K + 1,), cls_occ_mod (the modules with an occludable face, by
class); cls_free (K,) each class's modules without one (their readings are always the class's)."""

BooleanTables = namedtuple("BooleanTables", "nf line_table pump_table cls_nface cls_wrench per_face face_mod "
                                            "face_bit mod_face_ptr mod_faces face_cell cls_csum dir_force dir_torque "
                                            "cell_size lines_gated n_lines mem_src has_table tab_cls_idx tab_lines tab_wrench tab_count "
                                            "exact_sums face_int face_unit face_grp grp_cls grp_bit")
BooleanTables.__doc__ = """line_table (2^(2nf),), pump_table (2^(2nf+M),) uint8; cls_nface (K, nf);
cls_wrench (K, nf, 6); per_face (F, 6); face_mod, face_bit (F,); mod_face_ptr (N + 1,), mod_faces (F,)
(CSR: each module's actuated faces); the pump census (sensor noise, :func:`pump_census`): face_cell (F, 3)
int64 each face's module cell (relative to the robot's lowest corner), cls_csum (K, nf, 3) int64 those
cells summed per class and direction, dir_force (nf, 3) and dir_torque (nf, 3) a pump's force in each
direction and the torque of that force at the face of cell 0, cell_size the module size;
lines_gated: the pumps read no goal bit (only contact bits and lines) and clearing a goal bit never
turns a line on (:func:`lines_monotone`), so blocked sight lines matter only through the lines;
n_lines M; mem_src (S,) for a controller whose state bits copy its lines (``line_memory``): the line
each state bit copies (the state word, the same in every module, is ``Work.mem[0]``; pump_table then
reads it at bits 2nf + M ..), (0,) otherwise;
tab_cls_idx (R, K), tab_lines (R,), tab_wrench (R, 2^M, 6), tab_count (R, 2^M) when has_table (else empty);
exact_sums, face_int (6, F), face_unit (6,): the pump wrenches as integers (:func:`exact_face_units`);
face_grp (F,) uint8: each face's (class, direction) group, grp_cls, grp_bit (G,) the groups (G <= 63, so that a step's
commanded pumps of all groups are one int64 word; (0,) arrays when there are more: :func:`face_groups`)."""

StateTables = namedtuple("StateTables", "nf n_state n_lines sup_ptr sup_pos tab_ptr tab init quorum drive_mask "
                                        "pump_mask state_mask copy_src reg_start reg_len reg_src reg_shift pumps_by_class cls_count "
                                        "cls_live rel_in rel_state "
                                        "cls_lines cls_nface cls_wrench "
                                        "per_face face_mod face_bit mod_face_ptr mod_faces "
                                        "by_words slot_of cls_slot_ptr slot_c slot_valid slot_noise cube_ptr lit_ptr lit_pos lit_neg eq_inv "
                                        "exact_sums face_int face_unit face_grp grp_cls grp_bit")
StateTables.__doc__ = """A controller with state or quorum lines (:mod:`mhpsim.engine.stateful`): per-equation tables
sup_ptr (E+1,), sup_pos, tab_ptr (E+1,), tab uint8 (:meth:`BooleanController.program`); init: the initial
state word; quorum (M,) drivers needed per line (1: wired OR); drive_mask, pump_mask, state_mask: the word
bits the line, pump and (non-copy) next-state equations read; copy_src (S,) the word bit a next state
copies, -1 for an equation; reg_start, reg_len, reg_src (G,): the copies as shift registers (state bits
reg_start .. reg_start + reg_len - 1 take word bit reg_src and the bits before them; reg_shift: the state bits
that take the bit before them, so that next = (state << 1) & reg_shift | the registers' new readings);
pumps_by_class: the pump equations read contact bits and lines only (so a class's modules share their pumps);
cls_lines (K,) the lines a module of the class can drive at all; rel_in, rel_state (K,): the input (c, d) and state
bits that can influence a module of the class (read by an equation that matters for it, or by the next state of
a bit that does): a module parts from its class only over those, and rejoins when those agree; cls_count (K,); cls_live (K,) False for a class whose
modules can influence nothing (no actuated face, and every line equation false whatever the readings and
state given the class's contact bits: such modules, e.g. the interior of a box, are not evaluated);
the rest as in BooleanTables.

Bit-sliced evaluation (``by_words``, chosen by :func:`words_mode`; :mod:`mhpsim.engine.stateful`): the modules
of live classes in *slots*, class by class (``cls_slot_ptr`` (K+1,): class k's slots; ``slot_of`` (N,): a
module's slot, -1 for a module of a class that is not live), 64 slots a word; ``slot_c`` (nf, W) the slots'
contact bits as words, ``slot_valid`` (W,) the slots in use, ``slot_noise`` (L,) each slot's place in the
sensor-noise stream (``Noise.surf_mod``; set by :class:`Plan`); the equations as sums of products
(:func:`_cubes`)."""

StateWork = namedtuple("StateWork", "nd div isdiv ndiv st k1 drive kp pm ks ns cst ck1 cdrive ckp cpm cks cns drivers "
                                     "cmemo csum wd wdb ws ws2 wmemo wm wv fdelta wt wh")
StateWork.__doc__ = """Per trial: nd (1,) modules apart from their class, div (N,) their list, isdiv (N,), ndiv (K,)
per class; per module (N,) and per
class (K,): state, the last drive key and drives, pump key and pump mask, next-state key and the
equations' next-state bits; drivers (M,).  A key is the unit's word masked to what the equations read;
cmemo (4,) and csum (6,): the class units' last pump sums (valid flag, rank code, lines, pump count;
the wrench), reused while the code and lines repeat and no class state changed; bit-sliced evaluation
(:data:`StateTables` ``by_words``): wd (nf, W) the slots' goal bits this step, wdb (nf, W) those of their classes
(for the rank code ``wmemo[0]``), ws, ws2 (S, W) the slots' state and next state, wm, wv (64 W,) the slots'
sensor-noise masks and held values this step; fdelta (F,) the changes of the pumps actuation noise replaces;
wt (2, W) scratch rows of the bit-sliced equations; wh (2 nf, W) the held model's faulty sensors and their
values as the slots' words, for the trial whose sensor key is wmemo[2] (wmemo (3,): [1] = 1 once built;
:func:`mhpsim.engine.stateful._word_noise`)"""

Central = namedtuple("Central", "dim a_pinv b_pinv per_face lam_length tau_t tau_r face_mod face_bit "
                                "exact_sums face_int face_unit rows")
Central.__doc__ = """a_pinv, b_pinv (3, F): the pseudo-inverse allocation (F, 3) transposed; per_face (F, 6); gains;
exact_sums, face_int (6, F), face_unit (6,): the pump wrenches as integers (:func:`exact_face_units`);
rows: the faces in rows (:class:`CentralRows`, :func:`central_rows`; no rows: the commands face by face)."""

CentralRows = namedtuple("CentralRows", "side_ptr row_ptr row_face row_ij fit dev pre row_alloc row_int")
CentralRows.__doc__ = """A large box's faces as rows, for the centralized controller's pumps without a pass
over every face (:func:`mhpsim.engine.kernels.central_control`, docs/controllers.md "Centralized").
Per side s (direction and plane; S sides), its rows side_ptr[s]:side_ptr[s + 1] (side_ptr (S + 1,));
per row r, its faces row_face[row_ptr[r]:row_ptr[r + 1]] (row_ptr (R + 1,), row_face (F,): face indices)
at lateral lattice coordinates (i, j0 + t), t = 0, 1, ... (row_ij (R, 2): i, j0); fit (S, 3, 6): each of
the six allocation rows (a_pinv, then b_pinv) fitted as k0 + ki i + kj j over the side's faces;
dev (S, 6): a bound on |allocation - fit| there (twice the largest residual plus 1e-12 of the largest
entry); pre (F + 1, 6) int64: prefix sums of face_int in row_face order; row_alloc (F, 6), row_int (F, 6)
int64: each face's allocation (a_pinv, then b_pinv) and face_int in row_face order (one cache line a face)."""

#: the centralized controller takes a box's pumps by rows (:class:`CentralRows`) from this many faces
#: (a 32^3 box has 6,144; below, the vector loop over every face was as fast or faster: docs/performance.md)
CENTRAL_ROWS_MIN = 6144

Noise = namedtuple("Noise", "model hold ps pa shift alias_bits alias_word surf_mod int_class int_cdf "
                             "pa_bits pa_half_bits dense dense_pos dense_ptr dir_ptr dir_pos "
                             "dir_cell dir_face dir_step")
Noise.__doc__ = """model: 0 replace, 1 flip, 2 held, 3 burst (docs/model.md "Noise models");
ps, pa: sensor and actuation noise; shift: nf (goal sensors) or 0 (contact too);
hold: steps a burst lasts (burst model);
alias_bits (b), alias_word (2^b,) uint64: the Walker table (:func:`alias_words`) of the law of a
module's sensor mask e (bit i: sensor i is flipped this step (replace, flip), faulty this trial
(held), hit this step (burst); e = 0: unchanged), from which the kernels draw each module's mask
with one 64-bit stream element; surf_mod (S,) the modules with an outer face, grouped by class
(class k at dense_ptr[k]:dense_ptr[k + 1], dense_ptr (K + 1,));
int_class: the interior modules' class (-1: none); int_cdf (2^M,) CDF of their lines' OR;
pa_bits: :func:`uniform_threshold` of pa; dense: every surface module's inputs and pumps are
evaluated in turn, without exceptions (:func:`mhpsim.engine.kernels.dense_sensor_noise`; the census
is exact, so the trials are the same either way; chosen for speed where a module is changed with
probability >= DENSE_HIT_PROB); dense_pos (N,) each module's place in surf_mod (-1: interior);
pa_half_bits: :func:`uniform_threshold` of pa / 2 (a replaced pump is on iff u >= pa / 2);
the actuated faces by direction, for the dense census: direction i's at dir_ptr[i]:dir_ptr[i + 1]
(dir_ptr (nf + 1,)), each with its module's place in surf_mod dir_pos (F,), that module's cell
dir_cell (3, F) int64 (from the robot's least corner, as BooleanTables.face_cell; one row per
axis), the face's index dir_face (F,) (its actuation stream
element) and dir_step (F,) uint64 that index times the stream's golden increment (the element's
offset from the step's key, :func:`mhpsim.engine.kernels.uniform`, without a multiplication a step)."""

Work = namedtuple("Work", "ranks cls_idx cls_pmask exc_list mod_idx exc_count gl R g rel thrust x v w q rec_pumps "
                           "rec_d pump_on prev qs_cache qs_n qs_ws qs_wm occ_witness occ_cgeo occ_z occ_bin occ_look goal_w goal_u goal_i goal_key "
                           "burst_end burst_val burst_act burst_on burst_n burst_k pump_end pump_val memo memo_sum pump_key occ_cand "
                           "occ_cand_ptr drv_cls hit_list census census_memo dense_idx dense_pm held_masks held_key mem drag_memo line_wit exc_prev exc_key exc_sum act_draw held_sums held_ctl held_thrust "
                           "occ_kbin occ_kdep cls_lru cls_keep cand_lru exc_lru")
Work.__doc__ = """Scratch of one thread: per-class and per-module buffers, the body state and recording rows;
memo (12,): the rank code that cls_idx holds (memo[1..3] the (code, lines) whose group word (:func:`mhpsim.engine.kernels._group_word`) memo[3] holds), a cache of class pump sums: slot
:func:`mhpsim.engine.kernels._sum_slot` of (code, lines) holds in pump_key (PUMP_SLOTS, 3) the (code, lines) whose class pump sum memo_sum
(PUMP_SLOTS, 6) holds and its count (-1: empty); for the last S = ``code_slots(O, N)`` rank codes (slot s by
:func:`mhpsim.engine.kernels.code_slot` of cand_lru (2, S + 1)) the occludable faces listed in occ_cand[s] (O,) (those whose class
reads the goal, per direction from occ_cand_ptr[s] (7,); occ_cgeo[s] (3, O) their ``Sense.occ_geo`` by place in occ_cand;
occ_z, occ_bin (O,) their depths and table bins this step, occ_look (O,) those to look at:
:func:`mhpsim.engine.kernels.occlusion_exceptions`), and the code and number (memo[5], memo[6]) of
the classes listed in drv_cls (K,) (those whose inputs drive a line), and the code (memo[9]) whose
line bounds memo[10] (the lines some class drives, sight lines ignored) and memo[11] (those driven by
a module no sight line can block) hold (:func:`mhpsim.engine.kernels.gated_lines`); -1: none (each
depends on the code alone); hit_list (max(N, F),): the modules or faces a noise draw hit this step; census (nf, 4)
int64 the pump census (per direction: active pumps, their cells' sum), census_memo (nf, 4) the class
part of it for the (code, lines) in memo[7], memo[8]; dense_idx, dense_pm (N,): each surface module's
inputs and pump mask this step (``Noise.dense``); held_masks (N,) the held model's masks and values
of the trial whose sensor key is held_key[0] (held_key (7,) uint64; [1] = 1 once drawn; the draws are
once per trial; held_key[2] the actuation key of the trial whose draws act_draw holds, [3] = 1 once drawn);
held_sums (HELD_SLOTS, 9) int64 the held model's replaced-pump sums of that trial (:func:`mhpsim.engine.kernels.held_pump_sums`):
per slot 1 (filled), the group word, the count change and the six integer sums; held_ctl (HELD_CONTROL_SLOTS, 5)
int64 and held_thrust (HELD_CONTROL_SLOTS, 6) the held model's control steps of the trial whose sensor key is
held_key[4] and actuation key held_key[5] ([6] = 1 once set; :func:`mhpsim.engine.kernels.held_control`): per slot 1 (filled), the rank code,
the state word, the lines and the pump count, and the wrench; burst_end (bits, N) int32 (step numbers below 2 MAX_STEPS + 2 < 2^31: 8 to a vector), burst_val (N,), burst_act, burst_on (N,), burst_n (1,): the burst model's
state per sensor, by place in surf_mod (every module), and its list of modules in a burst (the
exception path); burst_k (1,) the step; pump_end, pump_val (F,) int32 the pumps' bursts (as burst_end); mem (2,): the state word
of a controller whose state copies its lines (``BooleanTables.mem_src``) and its initial value; drag_memo the drag
kernel's scratch (:func:`new_drag_memo`); line_wit (MAX_LINES,) per line the module that drove it when
:func:`mhpsim.engine.kernels.gated_lines` last settled it (-1: none yet; a hint that changes no result);
exc_prev (S, 2N) the exceptions (module, input index) in list order of the last step with each of the last S rank
codes (slot by exc_lru (2, S + 1)), exc_key (S, 3) its rank code, lines and number of exceptions, exc_sum (S, 7) their
pump corrections (wrench, count): reused while the three agree (:func:`mhpsim.engine.kernels._same_exceptions`); act_draw (F,) each actuated face's
actuation-noise draw this step where the pumps are not replaced inside the dense census
(:func:`mhpsim.engine.kernels.actuation_draws`; not for burst; under the held model the trial's draws, made
once: :func:`mhpsim.engine.kernels.pump_draws`); occ_kbin (S, 2, O) int64 and occ_kdep (S, O), by place in
occ_cand[s]: the direction-table bin the candidate was last looked up in (-1: none yet), that bin's mark and sure bits
(row 1: mark | sure << 1) and its depth (:func:`mhpsim.engine.kernels.table_entries`); cls_keep (CODE_SLOTS, K) the class
inputs of the last CODE_SLOTS rank codes, slot by cls_lru (2, CODE_SLOTS + 1)
(:func:`mhpsim.engine.kernels.kept_class_inputs`)"""

#: rank codes whose class inputs, candidate faces and exception corrections a work keeps
#: (:func:`mhpsim.engine.kernels.code_slot`)
CODE_SLOTS = 4
#: ... but one only where the candidate lists and exception records of CODE_SLOTS codes would exceed
#: this many bytes a work
CODE_SLOT_BYTES = 16 * 2**20


def code_slots(occludable: int, modules: int) -> int:
    """Slots of a work's candidate lists and exception records for a robot of ``occludable``
    occludable faces and ``modules`` modules (56 bytes a face and 16 a module, a slot): CODE_SLOTS
    where they fit in CODE_SLOT_BYTES and some face is occludable (else no exception without
    sensor noise: one)."""
    fits = CODE_SLOTS * (56 * occludable + 16 * modules) <= CODE_SLOT_BYTES
    return CODE_SLOTS if fits and occludable > 0 else 1

#: the part of :data:`Work` that the table kernel (:func:`mhpsim.engine.kernels.run_table`) reads: each
#: array of a kernel's arguments costs compile time (its Python wrapper unboxes every one), and this
#: kernel is the one a first run on a box compiles (docs/performance.md "A first run's compile time")
TableWork = namedtuple("TableWork", "ranks g rel R thrust x v w q qs_n occ_witness goal_w goal_u goal_i goal_key mem "
                                     "drag_memo")


#: the parts of :data:`Sense` and :data:`BooleanTables` that the table kernel reads (its plane ranks and
#: class table), and that :func:`mhpsim.engine.kernels.fill_table` reads, for the same reason
TableSense = namedtuple("TableSense", "nf n_planes planes rank_stride")
TableControl = namedtuple("TableControl", "tab_lines tab_wrench tab_count")
ClassSense = namedtuple("ClassSense", "nf n_planes rank_stride cls_code cls_plane cls_count")
ClassControl = namedtuple("ClassControl", "nf line_table pump_table cls_nface cls_wrench")


def view(kind, struct):
    """The named structure ``kind`` (one of the views above) of the same arrays as ``struct``."""
    return kind(*(getattr(struct, f) for f in kind._fields))


def table_work(work: Work) -> TableWork:
    """The :data:`TableWork` view of a thread's scratch (the same arrays)."""
    return view(TableWork, work)
Out = namedtuple("Out", "done_step reached final_dist pump_count final_g status goals_reached goal_steps")
Out.__doc__ = """Per trial (B,): done_step, reached, final_dist, pump_count, final_g (B, 3) body frame,
status; goals_reached (B,) and goal_steps (B, W) the waypoints touched by face 1 and when (W = 0
unless the goal follows waypoints)."""
Rec = namedtuple("Rec", "stride valid pos quat vel omega pumps d lines goal")
Rec.__doc__ = """Recording, first axis the trial: valid (B, T), pos (B, T, 3), quat (B, T, 4), vel (B, T, 3),
omega (B, T, 3), pumps (B, T, F), d (B, T, F), lines (B, T, M), goal (B, T, 3) the goal's position
(world frame); stride 0: nothing recorded.  F = 0 (pumps and d with no columns): a recording of
poses only, whose steps take the paths of an unrecorded run (the kernels check the shape)."""

_MAX_THREADS_ENV = "MHPSIM_THREADS"


def default_threads() -> int:
    """Threads for one call: $MHPSIM_THREADS if set to a positive integer, else all cores."""
    env = os.environ.get(_MAX_THREADS_ENV)
    if env:
        try:
            n = int(env)
        except ValueError:
            raise MhpsimError(f"{_MAX_THREADS_ENV} must be a positive integer, got {env!r}") from None
        if n < 1:
            raise MhpsimError(f"{_MAX_THREADS_ENV} must be a positive integer, got {env!r}")
        return n
    return max(1, os.cpu_count() or 1)


def _c(a, dtype=None):
    return np.ascontiguousarray(a, dtype=dtype)


# ---------------------------------------------------------------- robot-only structures
def _per_robot(build):
    """Cache ``build(robot)`` on the (immutable) robot object."""
    key = f"_engine_{build.__name__}"

    @functools.wraps(build)
    def cached(robot: Robot):
        hit = robot.__dict__.get(key)
        if hit is None:
            hit = build(robot)
            robot.__dict__[key] = hit
        return hit
    return cached


#: rectangles of at most this many faces (non-box robots) are summed face by face
SMALL_RECT = 8


#: robots with at most this many drag columns have them summed one by one at every drag evaluation
#: (``Drag.col_direct``); more, and the kernel keeps the sums of the columns with u.n > 0 per direction
#: (docs/performance.md "Drag of small robots, column by column": measured crossover)
DIRECT_COLUMNS = 32


#: the integer moment sums of a drag column (:func:`drag_columns`): (kind, a, b) of sum w X^a Y^b, kind 0:
#: w = the column's faces, 1: w = the sum of their Z, 2: w = the sum of their Z^2 (moments of degree 3, 2, 1)
COLUMN_MOMENTS = tuple((k, a, n - a) for k, top in ((0, 3), (1, 2), (2, 1)) for n in range(top + 1) for a in range(n, -1, -1))


def drag_columns(single, com, s) -> tuple:
    """The faces of small rectangles as columns, for the drag kernel's moment sums.

    ``single[d]`` (direction d = 2 axis + (sign > 0)): integer (Z, X, Y) of each face, doubled
    lattice coordinates of its centre along the normal and the two lateral axes (a + 1) % 3, (a + 2) % 3
    (so integers: 2 x lattice + 1, the normal one +-1 more).  The faces with the same (X, Y) lie on
    one line along the normal, where u.n is the same: one column.  With integer origins o near the
    centre of mass (doubled, ``2 com``) and h = s / 2, the body-frame coordinates are
    p = h (X - dx), q = h (Y - dy), r = h (Z - dz) (dx = 2 com - o).  Returns (cols (31, C): each
    column's p and q, its integer moments (:data:`COLUMN_MOMENTS`, of X - o, Y - o; exact in floating
    point) and its moments about the centre of mass, n, n p, n q, n p^2, n q^2, n p q, sum r, sum r^2,
    p sum r, q sum r (n its faces, r their coordinates along the normal); col_ptr (7,): the directions'
    starts; col_geo (6, 7): max |p|, max |q|, h, dx, dy, dz per direction and 1 where direction d's
    columns are the opposite direction's (the same p, q in the same order); col_direct: 1 when
    C <= DIRECT_COLUMNS).  For few columns the kernel sums the moments about the centre of mass over
    the columns where u.n > 0 at every evaluation; for more it keeps sums of the integer moments over
    them (exact) and turns them into moments about the centre of mass
    (:func:`mhpsim.engine.kernels.drag_wrench`)."""
    pq, ws, ptr, mom = [], [], [0], []
    lim, shift = np.zeros((6, 2)), np.zeros((6, 4))
    biggest = 0
    for d, g in enumerate(single):
        g = np.array(g, dtype=np.int64).reshape(-1, 3)
        a = d >> 1
        axes = (a, (a + 1) % 3, (a + 2) % 3)
        o = [int(round(2.0 * com[x])) for x in axes]
        dz, dx, dy = (2.0 * com[x] - oo for x, oo in zip(axes, o))
        shift[d] = 0.5 * s, dx, dy, dz
        n = 0
        if len(g):
            g = g - np.array(o, np.int64)
            key, inv = np.unique(g[:, 1:], axis=0, return_inverse=True)
            inv = inv.reshape(-1)
            X, Y = key[:, 0], key[:, 1]
            Z = g[:, 0]
            kinds = [np.bincount(inv, weights=None, minlength=len(key)).astype(np.int64),
                     np.zeros(len(key), np.int64), np.zeros(len(key), np.int64)]
            np.add.at(kinds[1], inv, Z)
            np.add.at(kinds[2], inv, Z * Z)
            w = np.stack([kinds[k] * X**i * Y**j for k, i, j in COLUMN_MOMENTS], axis=1)
            biggest = max(biggest, int(np.abs(w).sum(axis=0).max()))
            p, q = 0.5 * s * (X - dx), 0.5 * s * (Y - dy)
            pq.append(np.stack([p, q]))
            nf, sz, szz = (kk.astype(float) for kk in kinds)
            sr = 0.5 * s * (sz - nf * dz)                                   # sum r = h sum (Z - dz)
            srr = 0.25 * s * s * (szz - 2.0 * dz * sz + nf * dz * dz)       # sum r^2
            mom.append(np.stack([nf, nf * p, nf * q, nf * p * p, nf * q * q, nf * p * q, sr, srr, p * sr, q * sr]))
            ws.append(w)
            lim[d] = np.abs(p).max(), np.abs(q).max()
            n = len(key)
        ptr.append(ptr[-1] + n)
    if biggest >= 2**53:            # kept in floating point, exact below 2^53
        raise MhpsimError(f"robot too large for the drag's integer moment sums (a sum reaches {biggest})")
    col_pq = np.concatenate(pq, axis=1) if pq else np.zeros((2, 0))
    # a direction pairs with the opposite one when both have the same columns in the same order (the
    # same lines along the normal: then u.n on one is exactly minus u.n on the other, and the kernel
    # settles both in one pass)
    paired = np.zeros(6)
    for i in range(0, 6, 2):
        if ptr[i + 1] > ptr[i] and np.array_equal(col_pq[:, ptr[i]:ptr[i + 1]], col_pq[:, ptr[i + 1]:ptr[i + 2]]):
            paired[i] = paired[i + 1] = 1.0
    col_w = np.concatenate(ws) if ws else np.zeros((0, len(COLUMN_MOMENTS)), np.int64)
    col_mom = np.concatenate(mom, axis=1) if mom else np.zeros((10, 0))
    cols = np.concatenate([col_pq, col_w.T.astype(float), col_mom])      # the rows of Drag.cols
    direct = 1 if col_w.shape[0] <= DIRECT_COLUMNS else 0
    return (_c(cols), _c(np.array(ptr), np.int64),
            _c(np.concatenate([lim, shift, paired[:, None]], axis=1)), direct)


def new_drag_memo(drag) -> np.ndarray:
    """Empty scratch of the drag kernel's column sums (one per thread; no column inside u.n > 0): one
    float array in the layout of :mod:`mhpsim.engine.kernels` (``_M_ISUM`` ... ``_M_IN``): per direction
    the integer sums of the columns with u.n > 0, their moments about the centre of mass, the (A, B, C)
    of u.n = A + B q + C p at which they were found and a bound below which no column's u.n can have
    changed sign since (-1: none); the binomial shift's scratch; 1.0 for each column inside.  The drag
    is a function of the twist alone: the scratch only spares the work of finding where u.n > 0 again."""
    from mhpsim.engine import kernels as k
    assert k._NM == len(COLUMN_MOMENTS) and k._C_MOM == k._C_W + k._NM and drag.cols.shape[0] == k._C_MOM + 10
    buf = np.zeros(k._M_IN + drag.cols.shape[1])
    buf[k._M_REF + 3:k._M_TMP:4] = -1.0
    return buf


@_per_robot
def drag_rectangles(robot: Robot) -> Drag:
    """The robot's outer faces (all six directions) grouped into rectangles (dcoef 0)."""
    s = robot.module_size
    com = robot.com_lattice
    rows, coords = [], []
    cells = robot.cells
    for face in range(6):
        a = int(FACE_AXIS[face])
        sign = int(FACE_SIGN[face])
        pa, qa = (a + 1) % 3, (a + 2) % 3
        sel = robot.ext_face == face
        c = cells[robot.ext_module[sel]]
        if robot.is_box:
            groups = [(c[0, a], None)]
        else:
            groups = [(pl, None) for pl in np.unique(c[:, a])]
        for plane, _ in groups:
            on = c[c[:, a] == plane]
            p_lo, q_lo = on[:, pa].min(), on[:, qa].min()
            grid = np.zeros((on[:, pa].max() - p_lo + 1, on[:, qa].max() - q_lo + 1), dtype=bool)
            grid[on[:, pa] - p_lo, on[:, qa] - q_lo] = True
            for (i0, n_p, j0, n_q) in _rectangles(grid):
                pv = (np.arange(p_lo + i0, p_lo + i0 + n_p) + 0.5 - com[pa]) * s
                qv = (np.arange(q_lo + j0, q_lo + j0 + n_q) + 0.5 - com[qa]) * s
                ra = (plane + 0.5 - com[a]) * s + 0.5 * s * sign
                rows.append([a, float(sign), ra, pa, qa, pv[0], qv[0], s, 1.0 / s, n_p, n_q, -1.0])
                coords.append((pv, qv, (int(2 * plane + 1 + sign), int(p_lo + i0), int(q_lo + j0))))
    # non-box robots: rectangles of a few faces are cheaper summed face by face (no search)
    single = [[] for _ in range(6)]
    if not robot.is_box:
        keep = []
        for r, (pv, qv, lattice) in zip(rows, coords):
            if r[9] * r[10] <= SMALL_RECT:
                d = 2 * int(r[0]) + (1 if r[1] > 0 else 0)
                # doubled lattice coordinates of the faces' centres (drag_columns)
                Z2, P0, Q0 = lattice
                single[d].extend((Z2, 2 * (P0 + i) + 1, 2 * (Q0 + j) + 1)
                                 for i in range(len(pv)) for j in range(len(qv)))
            else:
                keep.append((r, (pv, qv, lattice)))
        rows, coords = [r for r, _ in keep], [c for _, c in keep]
    # twins: a rectangle (of more than one face) and the one of the same grid facing the other way
    first = {}
    for i, r in enumerate(rows):
        if r[9] * r[10] > 1:
            key = (r[0], r[5], r[6], r[9], r[10])
            j = first.get(key)
            if j is not None and rows[j][1] != r[1] and rows[j][11] == -1.0:
                rows[j][11], r[11] = float(i), -2.0
                del first[key]
            elif j is None:
                first[key] = i
    cols = drag_columns(single, com, s)
    if not rows:
        return Drag(np.zeros((0, 12)), np.zeros((0, 2, 4, 1)), *cols, 0.0)
    nmax = max(max(len(pv), len(qv)) for pv, qv, _ in coords)
    pre = np.zeros((len(rows), 2, 4, nmax + 1))
    for i, (pv, qv, _) in enumerate(coords):
        for j, vals in enumerate((pv, qv)):
            for m in range(4):
                pre[i, j, m, 1:len(vals) + 1] = np.cumsum(vals**m)
                pre[i, j, m, len(vals) + 1:] = pre[i, j, m, len(vals)]
    return Drag(_c(np.array(rows, dtype=float)), _c(pre), *cols, 0.0)


def _rectangles(grid: np.ndarray):
    """Greedy cover of the True cells of a 2D grid by disjoint rectangles (i0, ni, j0, nj)."""
    todo = grid.copy()
    out = []
    if todo.all():
        return [(0, grid.shape[0], 0, grid.shape[1])]
    for j0 in range(grid.shape[1]):
        col = todo[:, j0]
        i0 = 0
        while i0 < grid.shape[0]:
            if not col[i0]:
                i0 += 1
                continue
            i1 = i0
            while i1 + 1 < grid.shape[0] and col[i1 + 1]:
                i1 += 1
            j1 = j0
            while j1 + 1 < grid.shape[1] and todo[i0:i1 + 1, j1 + 1].all():
                j1 += 1
            todo[i0:i1 + 1, j0:j1 + 1] = False
            out.append((i0, i1 - i0 + 1, j0, j1 - j0 + 1))
            i0 = i1 + 1
    return out


@_per_robot
def geometry(robot: Robot) -> Geometry:
    lo, hi = robot.bbox_body
    outer = robot.cells[robot.is_edge_cell]
    return Geometry(bool(robot.is_box), _c(robot.occupancy), _c(robot.com_lattice, float),
                    float(robot.module_size), _c(lo, float), _c(hi, float), _c(outer, np.int64))


@_per_robot
def sense_tables(robot: Robot) -> Sense:
    """Plane ranks, contact classes and occludable faces of a robot (cached on it)."""
    nf = robot.n_faces
    N = robot.n_modules
    contact = robot.contact
    offs = face_offsets(robot)                        # (N, nf), the oracle's own floats
    planes, plane_of = [], np.full((N, nf), 1 << 30, dtype=np.int64)
    for i in range(nf):
        ext = ~contact[:, i]
        vals = np.unique(offs[ext, i])
        planes.append(vals)
        plane_of[ext, i] = np.searchsorted(vals, offs[ext, i])
    P = max(len(p) for p in planes)
    plane_arr = np.full((nf, P), np.inf)
    for i, p in enumerate(planes):
        plane_arr[i, :len(p)] = p
    n_planes = np.array([len(p) for p in planes], dtype=np.int64)
    stride = np.ones(nf, dtype=np.int64)
    for i in range(1, nf):
        stride[i] = stride[i - 1] * (n_planes[i - 1] + 1)
    code = (contact.astype(np.int64) << np.arange(nf)).sum(1)
    key = np.concatenate([code[:, None], plane_of], axis=1)
    # classes: one integer per key (mixed radix) where it fits in 62 bits, else rows
    radix = [1 << nf] + [int(n) + 1 for n in n_planes]
    if float(np.prod([float(x) for x in radix])) < 2.0**62:
        packed = np.zeros(N, dtype=np.int64)
        for col, base in zip(key.T, radix):
            packed = packed * base + np.where(col >= (1 << 30), base - 1, col)
        _, first, mod_class = np.unique(packed, return_index=True, return_inverse=True)
        uniq = key[first]
    else:
        uniq, mod_class = np.unique(key, axis=0, return_inverse=True)
    mod_class = mod_class.reshape(-1)
    # occludable: an outer face with some cell strictly in front of its plane
    cells = robot.cells
    lo, hi = cells.min(axis=0), cells.max(axis=0)
    occ_m, occ_f = [], []
    if not robot.is_box:
        for i in range(nf):
            a = int(FACE_AXIS[i])
            ext = np.nonzero(~contact[:, i])[0]
            front = cells[ext, a] < hi[a] if FACE_SIGN[i] > 0 else cells[ext, a] > lo[a]
            occ_m.append(ext[front])
            occ_f.append(np.full(int(front.sum()), i))
    occ_m = np.concatenate(occ_m) if occ_m else np.zeros(0, np.int64)
    occ_f = np.concatenate(occ_f) if occ_f else np.zeros(0, np.int64)
    occ_ptr = np.searchsorted(occ_f, np.arange(nf + 1))          # occ_f is sorted (by direction)
    ax = FACE_AXIS[occ_f]
    oc = cells[occ_m].astype(float)
    rows = np.arange(len(occ_m))
    occ_geo = np.stack([oc[rows, ax] + (FACE_SIGN[occ_f] > 0), oc[rows, (ax + 1) % 3] + 0.5,
                        oc[rows, (ax + 2) % 3] + 0.5], axis=1).reshape(-1, 3)
    K = len(uniq)
    by_mod = np.argsort(occ_m, kind="stable")
    mod_occ_ptr = np.concatenate([[0], np.cumsum(np.bincount(occ_m, minlength=N))])
    has_occ = np.zeros(N, np.bool_)
    has_occ[occ_m] = True
    occ_mods = np.nonzero(has_occ)[0]
    occ_mods = occ_mods[np.argsort(mod_class[occ_mods], kind="stable")]
    cls_occ_ptr = np.concatenate([[0], np.cumsum(np.bincount(mod_class[occ_mods], minlength=K))])
    cls_free = np.bincount(mod_class[~has_occ], minlength=K)
    return Sense(nf, _c(plane_arr), _c(n_planes), _c(stride), _c(uniq[:, 0], np.int64), _c(uniq[:, 1:], np.int64),
                 _c(np.bincount(mod_class, minlength=K), np.int64), _c(mod_class, np.int64),
                 _c(occ_m, np.int64), _c(occ_f, np.int64), _c(cells, np.int64),
                 *visibility_tables(cells, occ_m, occ_f), _c(occ_geo), _c(occ_ptr, np.int64),
                 _c(mod_occ_ptr, np.int64), _c(by_mod, np.int64), _c(cls_occ_ptr, np.int64), _c(occ_mods, np.int64),
                 _c(cls_free, np.int64))


def faces_of(robot: Robot):
    """(face_mod (F,), face_bit (F,)): module and face index of each actuated outer face."""
    act = robot.ext_active
    return _c(robot.ext_module[act], np.int64), _c(robot.ext_face[act], np.int64)


#: slots of the held model's cache of replaced-pump sums (``Work.held_sums``; a power of two)
HELD_SLOTS = 8
#: slots of the held model's cache of control steps (``Work.held_ctl``; a power of two)
HELD_CONTROL_SLOTS = 64


def new_work(robot: Robot, sense: Sense, burst_bits: int = 0, mem_init: int = 0) -> Work:
    """Scratch of one thread; ``burst_bits`` > 0 (the burst noise model: sensor bits per module)
    adds the per-sensor and per-pump burst state; ``mem_init``: the initial state word of a
    controller whose state copies its lines (:func:`memory_init`)."""
    K, N = len(sense.cls_code), robot.n_modules
    F = int(robot.ext_active.sum())
    O = len(sense.occ_mod)
    S = code_slots(O, N)
    nb, fb = (N, F) if burst_bits else (0, 0)
    z3 = [np.zeros(3) for _ in range(6)]
    return Work(np.zeros(sense.nf, np.int64), np.zeros(K, np.int64), np.zeros(K, np.int64),
                np.zeros(N, np.int64), np.full(N, -1, np.int64), np.zeros(K, np.int64), z3[0], np.zeros((3, 3)),
                z3[1], z3[2], np.zeros(6), z3[3], z3[4], z3[5], np.zeros(4), np.zeros(F, np.bool_), np.zeros(F, np.bool_),
                np.zeros(F, np.int64), np.zeros(6), np.zeros((64, 12)), np.zeros(1, np.int64), np.zeros(64),
                np.zeros((12, 6)), np.full(len(sense.occ_mod), -1, np.int64), np.zeros((S, 3, O)), np.zeros(O),
                np.zeros(len(sense.occ_mod), np.int64), np.zeros(len(sense.occ_mod), np.int64), np.zeros(3), np.zeros(3),
                np.zeros(1, np.int64), np.zeros(1, np.uint64),
                np.zeros((max(burst_bits, 1), nb), np.int32), np.zeros(nb, np.int64), np.zeros(nb, np.int64),
                np.zeros(nb, np.bool_), np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros(F if burst_bits else 0,
                                                                                             np.int32),
                np.zeros(F if burst_bits else 0, np.int32), np.full(12, -1, np.int64), np.zeros((PUMP_SLOTS, 6)),
                np.full((PUMP_SLOTS, 3), -1, np.int64), np.zeros((S, O), np.int64), np.zeros((S, 7), np.int64), np.zeros(K, np.int64),
                np.zeros(max(N, F), np.int64), np.zeros((sense.nf, 4), np.int64), np.zeros((sense.nf, 4), np.int64),
                np.zeros(N, np.int64), np.zeros(N, np.int64), np.zeros(N, np.int64), np.zeros(7, np.uint64),
                np.array([mem_init, mem_init], np.int64), new_drag_memo(drag_rectangles(robot)),
                np.full(MAX_LINES, -1, np.int64), np.zeros((S, 2 * max(N, 1)), np.int64), np.full((S, 3), -1, np.int64),
                np.zeros((S, 7)), np.zeros(F, np.int64), np.zeros((HELD_SLOTS, 9), np.int64),
                np.zeros((HELD_CONTROL_SLOTS, 5), np.int64), np.zeros((HELD_CONTROL_SLOTS, 6)),
                np.full((S, 2, O), -1, np.int64), np.zeros((S, O)), _lru(CODE_SLOTS), np.zeros((CODE_SLOTS, K), np.int64),
                _lru(S), _lru(S))


def _lru(slots: int) -> np.ndarray:
    """An empty :func:`mhpsim.engine.kernels.code_slot` cache of ``slots`` slots."""
    lru = np.zeros((2, slots + 1), np.int64)
    lru[0, :slots] = -1
    return lru


# ---------------------------------------------------------------- controller structures
#: the largest sum over the faces of |face_int| (:func:`exact_face_units`): below 2^53 with room for a
#: face counted twice (an exception's correction and a replaced pump) and for the class sums
EXACT_SUM_LIMIT = 1 << 50


def exact_face_units(per_face: np.ndarray):
    """(exact_sums, face_int (6, F) int32, face_unit (6,)): whether every wrench component of every
    pump is an integer multiple face_int[j, f] (below 2^31) of one power of two face_unit[j] with the
    faces' sum of |face_int[j]| below :data:`EXACT_SUM_LIMIT`.  Then every partial sum of the pump wrench,
    any faces with any signs in any order, is a multiple of face_unit[j] below 2^53 of it: exactly
    representable, so each floating-point addition is exact and the face-by-face sum in the
    oracle's order *is* float(sum of the integers) * face_unit[j] (docs/model.md "Lines and pumps").
    True for boxes of modules whose size is a power of two (the paper's robots); the engine sums
    the integers there (a vector loop) and the floats face by face elsewhere.  per_face (F, 6)."""
    F = per_face.shape[0]
    ints, unit = np.zeros((6, F), np.int32), np.ones(6)
    no = (False, ints, unit)
    for j in range(6):
        v = np.asarray(per_face[:, j], float)
        nz = v[v != 0.0]
        if nz.size == 0:
            continue
        if not np.all(np.isfinite(nz)):
            return no
        m, e = np.frexp(nz)                     # nz = m 2^e, 1/2 <= |m| < 1: m 2^53 an integer
        mant = np.abs(np.ldexp(m, 53)).astype(np.int64)
        low = e.astype(np.int64) - 53 + np.frexp((mant & -mant).astype(float))[1].astype(np.int64) - 1
        q = int(low.min())
        if q < -1000:
            return no
        k = np.ldexp(v, -q)
        if (not np.array_equal(np.ldexp(np.round(k), q), v) or np.abs(k).max() >= 2.0**31
                or np.abs(k).sum() >= EXACT_SUM_LIMIT):
            return no
        ints[j], unit[j] = np.round(k).astype(np.int32), np.ldexp(1.0, q)
    return True, ints, unit


def face_groups(face_cls: np.ndarray, face_bit: np.ndarray):
    """(face_grp (F,), grp_cls (G,), grp_bit (G,)): the faces' (class, direction) pairs numbered in
    order of their first face (the faces of a group command the same pump whenever their modules read
    as their class); three (0,) arrays when there are more than 63 groups."""
    keys = np.asarray(face_cls, np.int64) * 64 + np.asarray(face_bit, np.int64)
    uniq, first, grp = np.unique(keys, return_index=True, return_inverse=True)
    if len(uniq) > 63:
        return np.zeros(0, np.uint8), np.zeros(0, np.int64), np.zeros(0, np.int64)
    return _c(grp.reshape(-1), np.uint8), _c(uniq // 64, np.int64), _c(uniq % 64, np.int64)


def boolean_geometry(robot: Robot, per_face: np.ndarray, sense: Sense):
    """(cls_nface (K, nf), cls_wrench (K, nf, 6), per_face, face_mod, face_bit, mod_face_ptr, mod_faces)."""
    nf = robot.n_faces
    K = len(sense.cls_code)
    face_mod, face_bit = faces_of(robot)
    cls = sense.mod_class[face_mod]
    cls_nface = np.zeros((K, nf), np.int64)
    cls_wrench = np.zeros((K, nf, 6))
    np.add.at(cls_nface, (cls, face_bit), 1)
    np.add.at(cls_wrench, (cls, face_bit), per_face)
    order = np.argsort(face_mod, kind="stable")
    ptr = np.zeros(robot.n_modules + 1, np.int64)
    np.add.at(ptr, face_mod + 1, 1)
    ptr = np.cumsum(ptr)
    return _c(cls_nface), _c(cls_wrench), _c(per_face), face_mod, face_bit, ptr, _c(order, np.int64)


def pump_census(robot: Robot, per_face: np.ndarray, sense: Sense, face_mod: np.ndarray, face_bit: np.ndarray):
    """The tables of the exact pump census (docs/model.md "Lines and pumps"): with sensor noise the
    kernel counts, per face direction i, the active pumps n_i and the sum C_i of their modules' cells
    (integers, exact in any order), and the wrench is sum_i n_i (F_i, a_i x F_i) + (0, s C_i x F_i):
    a pump's force F_i is the same for every face of direction i and its face centre is s c + a_i
    for the module at cell c.  Returns (face_cell (F, 3), cls_csum (K, nf, 3), dir_force (nf, 3),
    dir_torque (nf, 3), s)."""
    nf, K, s = robot.n_faces, len(sense.cls_code), float(robot.module_size)
    cells = np.asarray(robot.cells, np.int64)
    rel = cells - cells.min(axis=0) if len(cells) else cells
    face_cell = _c(rel[face_mod], np.int64)
    centre = robot.ext_centre[robot.ext_active]
    dir_force, dir_torque = np.zeros((nf, 3)), np.zeros((nf, 3))
    for i in range(nf):
        on = face_bit == i
        if not on.any():
            continue
        force = per_face[on, :3]
        arm = centre[on] - s * face_cell[on]
        if np.abs(force - force[0]).max() > 0 or np.abs(arm - arm[0]).max() > 1e-9 * (1 + np.abs(arm).max()):
            raise AssertionError("pump census: faces of one direction differ in force or offset")
        dir_force[i], dir_torque[i] = force[0], np.cross(arm[0], force[0])
    cls_csum = np.zeros((K, nf, 3), np.int64)
    np.add.at(cls_csum, (sense.mod_class[face_mod], face_bit), face_cell)
    return face_cell, _c(cls_csum), _c(dir_force), _c(dir_torque), s


def lines_monotone(line_table: np.ndarray, nf: int) -> bool:
    """Whether clearing a goal bit d never turns a line on (line_table (2^(2nf),)): then a blocked
    sight line can only remove lines, and the engine settles them without listing every blocked
    face (:func:`mhpsim.engine.kernels.gated_lines`)."""
    lt = np.asarray(line_table).astype(np.int64)
    i = np.arange(len(lt))
    for f in range(nf):
        bit = 1 << (nf + f)
        on = i[(i & bit) != 0]
        if np.any(lt[on & ~bit] & ~lt[on]):
            return False
    return True


_GATED: dict = {}


def _lines_gated(line_table: np.ndarray, pump_table: np.ndarray, nf: int) -> bool:
    """``BooleanTables.lines_gated`` of a controller's tables, kept by a digest of them (a study
    builds a plan per robot and controller, and this depends on the controller alone; the digest,
    not the tables, is kept, so the cache holds a few bytes per controller)."""
    import hashlib
    h = hashlib.sha256(line_table.tobytes())
    h.update(pump_table.tobytes())
    key = (h.hexdigest(), nf)
    if key not in _GATED:
        _GATED[key] = lines_monotone(line_table, nf) and not pumps_read_goal(pump_table, nf)
    return _GATED[key]


def pumps_read_goal(pump_table: np.ndarray, nf: int) -> bool:
    """Whether some pump reads a goal bit d (pump_table (2^(2nf + H),))."""
    idx = np.arange(len(pump_table))
    d_mask = ((1 << nf) - 1) << nf
    return not np.array_equal(pump_table, pump_table[idx & ~d_mask])


#: most bits (2nf + M + S) of the pump table of a controller whose state copies its lines; above it
#: the controller runs on the stateful kernel
MAX_MEMORY_BITS = 22


def line_memory_of(ctl):
    """The controller's ``line_memory`` (the line each state bit copies) where the Boolean kernel
    runs it (its pump table fits ``MAX_MEMORY_BITS``), else None (the stateful kernel)."""
    mem = getattr(ctl, "line_memory", None)
    if mem is None or 4 * ctl.dim + ctl.num_lines + ctl.num_state > MAX_MEMORY_BITS:
        return None
    return mem


def memory_init(ctl) -> int:
    """The initial state word of a controller (0 without state)."""
    return sum(int(v) << j for j, v in enumerate(getattr(ctl, "state_init", ())))


def boolean_tables(robot: Robot, ctl, per_face: np.ndarray, sense: Sense) -> BooleanTables:
    from mhpsim.engine import kernels
    K = len(sense.cls_code)
    cls_nface, cls_wrench, per_face, face_mod, face_bit, ptr, order = boolean_geometry(robot, per_face, sense)
    M = ctl.num_lines
    mem = line_memory_of(ctl)
    line_table, pump_table = ctl.memory_tables if mem else (ctl.line_table, ctl.pump_table)
    line_table, pump_table = _c(line_table, np.uint8), _c(pump_table, np.uint8)
    mem_src = _c(mem or (), np.int64)
    R = int(np.prod(sense.n_planes + 1))
    empty = (np.zeros((0, K), np.int64), np.zeros(0, np.int64), np.zeros((0, 1 << M, 6)), np.zeros((0, 1 << M), np.int64))
    census = pump_census(robot, per_face, sense, face_mod, face_bit)
    base = BooleanTables(robot.n_faces, line_table, pump_table, cls_nface, cls_wrench, per_face, face_mod, face_bit,
                         ptr, order, *census, _lines_gated(line_table, pump_table, robot.n_faces),
                         M, mem_src, False, *empty, *exact_face_units(per_face),
                         *face_groups(sense.mod_class[face_mod], face_bit))
    if R * K > MAX_TABLE or R * (1 << M) * 7 > MAX_TABLE or mem:
        return base
    tabs = (np.zeros((R, K), np.int64), np.zeros(R, np.int64), np.zeros((R, 1 << M, 6)), np.zeros((R, 1 << M), np.int64))
    kernels.fill_table(view(ClassSense, sense), view(ClassControl, base), np.zeros(sense.nf, np.int64),
                       np.zeros(K, np.int64), np.zeros(6), *tabs)
    return base._replace(has_table=True, tab_cls_idx=tabs[0], tab_lines=tabs[1], tab_wrench=tabs[2], tab_count=tabs[3])


_CONTROL: dict = {}
#: (robot, controller) pairs whose controller tables are kept
CONTROL_KEPT = 16


def controller_tables(build, robot: Robot, ctl, per_face: np.ndarray, *rest):
    """``build(robot, ctl, per_face, *rest)`` (:func:`boolean_tables`, :func:`state_tables`,
    :func:`central_tables`), kept for the last ``CONTROL_KEPT`` (builder, robot, controller, pump
    wrenches): they depend on the robot and the controller alone (``rest`` is the robot's own
    :func:`sense_tables`), not on the drag, noise or goal of a plan, and a study builds a plan for
    each of its settings.  The wrenches are in the key by a digest of their bytes, the robot and the
    controller by identity (checked on a hit, as :func:`mhpsim.engine.trials.plan_for` does).  The
    kernels only read the tables."""
    import hashlib
    digest = hashlib.blake2b(np.ascontiguousarray(per_face, np.float64).data, digest_size=16).digest()
    key = (build.__name__, id(robot), id(ctl), digest)
    hit = _CONTROL.get(key)
    if hit is not None and hit[0] is robot and hit[1] is ctl:
        return hit[2]
    return remember(_CONTROL, key, (robot, ctl, build(robot, ctl, per_face, *rest)), CONTROL_KEPT)[2]


def state_tables(robot: Robot, ctl, per_face: np.ndarray, sense: Sense) -> StateTables:
    base = boolean_geometry(robot, per_face, sense)
    sup_ptr, sup_pos, tab_ptr, tab = ctl.program
    init = sum(int(v) << j for j, v in enumerate(ctl.state_init))
    M, S, pos = ctl.num_lines, ctl.num_state, ctl.word_bits()
    mask = lambda es: sum(1 << p for p in {int(x) for e in es for x in sup_pos[sup_ptr[e]:sup_ptr[e + 1]]})  # noqa: E731
    copy_src = np.full(S, -1, np.int64)
    for j, n in enumerate(ctl.state_names):
        e = ctl.equations[f"{n}'"].expr
        if e[0] == "var":
            copy_src[j] = pos[e[1]]
    drive_mask = mask(range(M))
    pump_mask = mask(range(M + S, M + S + robot.n_faces))
    cls_lines = _class_lines(robot, ctl, sense, sup_ptr, sup_pos, tab_ptr, tab)
    cls_live = (base[0].sum(axis=1) > 0) | (cls_lines != 0)
    regs = []                                   # (start, length, source word bit)
    j = 0
    while j < S:
        if copy_src[j] < 0:
            j += 1
            continue
        n = 1
        while j + n < S and copy_src[j + n] == 2 * robot.n_faces + j + n - 1:
            n += 1
        regs.append((j, n, int(copy_src[j])))
        j += n
    reg = np.array(regs, np.int64).reshape(-1, 3)
    nf = robot.n_faces
    c_and_lines = ((1 << nf) - 1) | (((1 << M) - 1) << (2 * nf + S))
    pumps_by_class = (pump_mask & ~c_and_lines) == 0
    state_mask = mask([M + j for j in range(S) if copy_src[j] < 0])
    rel_in, rel_state = _relevant_bits(ctl, sup_ptr, sup_pos, cls_lines, base[0])
    return StateTables(robot.n_faces, S, M, _c(sup_ptr), _c(sup_pos), _c(tab_ptr), _c(tab, np.uint8),
                       np.int64(init), _c(ctl.quorum_count(robot.n_modules)), np.int64(drive_mask),
                       np.int64(pump_mask), np.int64(state_mask), copy_src, _c(reg[:, 0]), _c(reg[:, 1]),
                       _c(reg[:, 2]), np.int64(sum(((1 << int(n)) - 2) << int(a) for a, n, _ in reg)),
                       bool(pumps_by_class), _c(sense.cls_count, np.int64), _c(cls_live), rel_in, rel_state, cls_lines,
                       *base, False, *_slots(robot, sense, cls_live),
                       *_cubes(_c(sup_ptr), _c(sup_pos), _c(tab_ptr), _c(tab, np.uint8),
                               list(range(M)) + [M + j for j in range(S) if copy_src[j] < 0]),
                       *exact_face_units(base[2]), *face_groups(sense.mod_class[base[3]], base[4]))


def _slots(robot: Robot, sense: Sense, cls_live: np.ndarray):
    """(slot_of (N,), cls_slot_ptr (K+1,), slot_c (nf, W), slot_valid (W,), slot_noise (L,)) of
    :data:`StateTables`: the modules of live classes, class by class, in module order within a class
    (slot_noise: here the slots' modules, made places in the noise stream by :class:`Plan`)."""
    K, nf = len(sense.cls_code), robot.n_faces
    cls_of = np.asarray(sense.mod_class)
    order = np.argsort(cls_of, kind="stable")
    order = order[np.asarray(cls_live)[cls_of[order]]]
    counts = np.bincount(cls_of[order], minlength=K)
    ptr = np.concatenate(([0], np.cumsum(counts))).astype(np.int64)
    slot_of = np.full(robot.n_modules, -1, np.int64)
    slot_of[order] = np.arange(len(order))
    W = max(1, -(-len(order) // 64))
    bits = np.zeros((nf, W * 64), bool)
    code = np.asarray(sense.cls_code)[cls_of[order]]
    for i in range(nf):
        bits[i, :len(order)] = (code >> i) & 1 == 1
    valid = np.zeros(W * 64, bool)
    valid[:len(order)] = True
    return slot_of, ptr, _bit_words(bits), _bit_words(valid[None])[0], order.astype(np.int64)


def _bit_words(bits: np.ndarray) -> np.ndarray:
    """(R, 64 W) bools -> (R, W) int64 words, slot s at bit s % 64 of word s // 64."""
    R, n = bits.shape
    w = np.packbits(bits.reshape(R, n // 64, 64), axis=-1, bitorder="little")     # (R, W, 8) bytes
    return np.ascontiguousarray(w).view("<u8")[..., 0].astype(np.uint64).view(np.int64).reshape(R, n // 64)


#: The most literals of a controller's line and next-state equations' covers (:func:`_cubes`) for bit-sliced
#: evaluation (:func:`words_mode`); above it the class units evaluate.
MAX_WORD_LITERALS = 512


#: Largest support for which an equation gets a sum-of-products cover (:func:`_cover`); above it the
#: class units evaluate (:func:`words_mode`).
MAX_COVER_SUPPORT = 12


#: Most implicants one round of :func:`_primes` may hold; a table that needs more gets no cover (the
#: class units evaluate it): a bound on the set-up time of any controller a user writes.
MAX_IMPLICANTS = 20000


def _primes(on: np.ndarray, k: int) -> list | None:
    """Prime implicants (value, don't-care mask) of the minterms ``on`` over k bits (Quine–McCluskey);
    None beyond :data:`MAX_IMPLICANTS`."""
    cur = {(int(m), 0) for m in on}
    primes = []
    while cur:
        if len(cur) > MAX_IMPLICANTS or len(primes) > MAX_IMPLICANTS:
            return None
        nxt, used = set(), set()
        for v, dc in cur:
            for b in range(k):
                bit = 1 << b
                if (dc | v) & bit == 0 and (v | bit, dc) in cur:
                    nxt.add((v, dc | bit))
                    used.add((v, dc))
                    used.add((v | bit, dc))
        primes += sorted(cur - used)
        cur = nxt
    return primes


def _cover(t: np.ndarray, k: int) -> list | None:
    """A small sum-of-products cover of a truth table over k bits: primes chosen greedily (most new
    minterms, then fewest literals), as (value, care mask) cubes; None where :func:`_primes` gives up."""
    on = np.nonzero(t)[0]
    if len(on) == 0:
        return []
    primes = _primes(on, k)
    if primes is None or len(primes) > MAX_WORD_LITERALS:
        return None
    val = np.array([v for v, _ in primes], np.int64)
    dc = np.array([d for _, d in primes], np.int64)
    covers = (on[None, :] & ~dc[:, None]) == val[:, None]          # (primes, minterms)
    free = np.array([bin(int(d)).count("1") for d in dc])            # a prime's don't-cares
    left = np.ones(len(on), bool)
    out = []
    full = (1 << k) - 1
    while left.any():
        gain = (covers & left).sum(axis=1)
        best = int(np.lexsort((-free, -gain))[0])                     # most new minterms, then fewest literals
        left &= ~covers[best]
        out.append((int(val[best]), full & ~int(dc[best])))
    return out


_CUBES: dict = {}


def _cubes(sup_ptr, sup_pos, tab_ptr, tab, wanted):
    """(cube_ptr (E+1,), lit_ptr (C+1,), lit_pos (L,), lit_neg (L,), eq_inv (E,)) of :data:`StateTables`:
    each equation in ``wanted`` as a sum of products of word bits (a literal: the bit ``lit_pos``,
    complemented where ``lit_neg`` is -1), of its ones or (``eq_inv`` -1) of its zeros, whichever has
    fewer literals; the others, and an equation whose support exceeds :data:`MAX_COVER_SUPPORT`, get none
    (``eq_inv`` -2).  Kept per program (a controller's covers are built once a process)."""
    key = (sup_ptr.tobytes(), sup_pos.tobytes(), tab.tobytes(), tuple(wanted))
    hit = _CUBES.get(key)
    if hit is None:
        hit = remember(_CUBES, key, _build_cubes(sup_ptr, sup_pos, tab_ptr, tab, set(wanted)), 64)
    return hit


def _build_cubes(sup_ptr, sup_pos, tab_ptr, tab, wanted):
    cube_ptr, lit_ptr, lit_pos, lit_neg, inv = [0], [0], [], [], []
    for e in range(len(sup_ptr) - 1):
        pos = [int(x) for x in sup_pos[sup_ptr[e]:sup_ptr[e + 1]]]
        t = np.asarray(tab[tab_ptr[e]:tab_ptr[e + 1]])
        if len(pos) > MAX_COVER_SUPPORT or e not in wanted:
            inv.append(-2)
            cube_ptr.append(len(lit_ptr) - 1)
            continue
        ones, zeros = _cover(t, len(pos)), _cover(1 - t, len(pos))
        if ones is None and zeros is None:
            inv.append(-2)
            cube_ptr.append(len(lit_ptr) - 1)
            continue
        size = lambda cv: sum(bin(c).count("1") for _, c in cv) + len(cv) if cv is not None else 1 << 62  # noqa: E731
        use_zeros = size(zeros) < size(ones)
        for v, care in (zeros if use_zeros else ones):
            for q, p in enumerate(pos):
                if (care >> q) & 1:
                    lit_pos.append(p)
                    lit_neg.append(((v >> q) & 1) - 1)
            lit_ptr.append(len(lit_pos))
        inv.append(-1 if use_zeros else 0)
        cube_ptr.append(len(lit_ptr) - 1)
    return (np.array(cube_ptr, np.int64), np.array(lit_ptr, np.int64), np.array(lit_pos, np.int64),
            np.array(lit_neg, np.int64), np.array(inv, np.int64))


def word_literals(tables: StateTables) -> int:
    """Literals of one bit-sliced step per word: the line equations' and the next-state equations'
    that are not copies (-1: one of them has no cover)."""
    M, S = tables.n_lines, tables.n_state
    eqs = list(range(M)) + [M + j for j in range(S) if tables.copy_src[j] < 0]
    if any(tables.eq_inv[e] == -2 for e in eqs):
        return -1
    return int(sum(int(tables.lit_ptr[tables.cube_ptr[e + 1]] - tables.lit_ptr[tables.cube_ptr[e]]) for e in eqs))


#: Sensor noise from which bit-sliced evaluation runs (:func:`words_mode`, docs/performance.md "Bit-sliced
#: state").
WORDS_FROM_SENSOR_NOISE = 0.01


def words_mode(tables: StateTables, params) -> bool:
    """Whether the stateful kernel evaluates every live module bit-sliced (64 a word) instead of one unit
    per class and the modules apart: with sensor noise of at least :data:`WORDS_FROM_SENSOR_NOISE`
    (where most modules are apart) and pumps that are the class's (the wrench summed per class: the same
    sums either way), within :data:`MAX_WORD_LITERALS`.  Both evaluate every module's equations exactly:
    the choice changes the time, never a result (tests/test_stateful.py)."""
    return bool(tables.pumps_by_class and float(params.sensor_noise) >= WORDS_FROM_SENSOR_NOISE
                and 0 <= word_literals(tables) <= MAX_WORD_LITERALS)


def _relevant_bits(ctl, sup_ptr, sup_pos, cls_lines, cls_nface):
    """(rel_in (K,), rel_state (K,)) bit masks, see :class:`StateTables`."""
    nf, S, M = ctl.n_faces, ctl.num_state, ctl.num_lines
    sup = [set(int(x) for x in sup_pos[sup_ptr[e]:sup_ptr[e + 1]]) for e in range(len(sup_ptr) - 1)]
    K = len(cls_lines)
    rel_in, rel_state = np.zeros(K, np.int64), np.zeros(K, np.int64)
    for k in range(K):
        eqs = [e for e in range(M) if (int(cls_lines[k]) >> e) & 1]
        eqs += [M + S + i for i in range(nf) if cls_nface[k, i] > 0]
        bits = set().union(*(sup[e] for e in eqs)) if eqs else set()
        todo = [b - 2 * nf for b in bits if 2 * nf <= b < 2 * nf + S]
        seen = set()
        while todo:                     # the state bits that matter, through their next-state equations
            j = todo.pop()
            if j in seen:
                continue
            seen.add(j)
            bits |= sup[M + j]
            todo += [b - 2 * nf for b in sup[M + j] if 2 * nf <= b < 2 * nf + S]
        rel_in[k] = sum(1 << b for b in bits if b < 2 * nf)
        rel_state[k] = sum(1 << j for j in seen)
    return rel_in, rel_state


def _class_lines(robot: Robot, ctl, sense: Sense, sup_ptr, sup_pos, tab_ptr, tab) -> np.ndarray:
    """(K,) bit mask of the lines whose equation can be true for the class's contact bits (whatever the
    goal readings and the state; contact sensors are exact unless contact noise is on, which
    :class:`Plan` then treats as every line)."""
    nf = robot.n_faces
    out = np.zeros(len(sense.cls_code), np.int64)
    for k, code in enumerate(sense.cls_code):
        for e in range(ctl.num_lines):
            pos = sup_pos[sup_ptr[e]:sup_ptr[e + 1]]
            t = tab[tab_ptr[e]:tab_ptr[e + 1]]
            idx = np.arange(len(t))
            ok = np.ones(len(t), bool)
            for j, p in enumerate(pos):
                if p < nf:                                  # a contact bit: fixed by the class
                    ok &= ((idx >> j) & 1) == ((int(code) >> int(p)) & 1)
            if t[ok].any():
                out[k] |= 1 << e
    return out


def new_state_work(robot: Robot, sense: Sense, ctl, tables: StateTables) -> StateWork:
    N, K, M = robot.n_modules, len(sense.cls_code), max(ctl.num_lines, 1)
    z = lambda n: np.zeros(n, np.int64)                 # noqa: E731
    nf, W, S = robot.n_faces, tables.slot_valid.shape[0], ctl.num_state
    zw = lambda r: np.zeros((r, W), np.int64)            # noqa: E731
    return StateWork(z(1), z(N), np.zeros(N, np.bool_), z(K), *(z(N) for _ in range(7)), *(z(K) for _ in range(7)),
                     z(M), z(4), np.zeros(6), zw(nf), zw(nf), zw(S), zw(S), np.full(3, -1, np.int64), z(64 * W), z(64 * W),
                     z(tables.face_mod.shape[0]), zw(2), zw(2 * nf))


def central_tables(robot: Robot, ctl, per_face: np.ndarray) -> Central:
    Ap, Bp = ctl.allocation(robot)
    gk = ctl.gains
    L = float(robot.extent.max() * robot.module_size)
    face_mod, face_bit = faces_of(robot)
    # the allocation transposed: the kernel's loop over faces reads rows (vector loads)
    a_pinv, b_pinv = _c(np.asarray(Ap, float).T), _c(np.asarray(Bp, float).T)
    exact = exact_face_units(per_face)
    return Central(int(ctl.dim), a_pinv, b_pinv, _c(per_face),
                   L * float(gk["lam"]),
                   float(gk["tau_t"]), float(gk["tau_r"]), face_mod, face_bit, *exact,
                   central_rows(robot, face_mod, face_bit, np.vstack([a_pinv, b_pinv]), exact[0], exact[1]))


def _no_rows() -> CentralRows:
    z = np.zeros(1, np.int64)
    return CentralRows(z, z.copy(), np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 3, 6)), np.zeros((0, 6)),
                       np.zeros((1, 6), np.int64), np.zeros((0, 6)), np.zeros((0, 6), np.int64))


def central_rows(robot: Robot, face_mod: np.ndarray, face_bit: np.ndarray, alloc: np.ndarray, exact: bool,
                 face_int: np.ndarray) -> CentralRows:
    """The faces of a 3D box of at least :data:`CENTRAL_ROWS_MIN` faces with integer pump wrenches
    (``exact``) as rows (:class:`CentralRows`); no rows otherwise (the kernel then takes every face's
    command).  alloc (6, F): a_pinv and b_pinv stacked.  On a box each side's allocation is an affine
    function of the face's lateral coordinates up to rounding (the pseudo-inverse of pump wrenches
    that are affine in them), which the fit's residual bound ``dev`` covers."""
    F = len(face_mod)
    if not (robot.is_box and robot.dim == 3 and exact and F >= CENTRAL_ROWS_MIN and np.all(np.isfinite(alloc))):
        return _no_rows()
    cells = np.asarray(robot.cells, np.int64)[face_mod]
    sides, rows, faces, ij, fits, devs = [0], [0], [], [], [], []
    for d in range(6):
        a, lx, ly = d >> 1, ((d >> 1) + 1) % 3, ((d >> 1) + 2) % 3
        for plane in np.unique(cells[face_bit == d, a]):
            sel = np.flatnonzero((face_bit == d) & (cells[:, a] == plane))
            i, j = cells[sel, lx].astype(float), cells[sel, ly].astype(float)
            X = np.column_stack([np.ones(len(sel)), i, j])
            coef, *_ = np.linalg.lstsq(X, alloc[:, sel].T, rcond=None)          # (3, 6)
            res = np.abs(X @ coef - alloc[:, sel].T).max(axis=0)
            fits.append(coef)
            devs.append(2.0 * res + 1e-12 * np.abs(alloc[:, sel]).max(axis=1))
            order = np.lexsort((cells[sel, ly], cells[sel, lx]))
            sel = sel[order]
            for ri in np.unique(cells[sel, lx]):
                row = sel[cells[sel, lx] == ri]
                jj = cells[row, ly]
                if not np.array_equal(jj, np.arange(jj[0], jj[0] + len(jj))):
                    return _no_rows()                                           # not a full row
                faces.extend(row.tolist())
                ij.append((float(ri), float(jj[0])))
                rows.append(len(faces))
            sides.append(len(rows) - 1)
    row_face = np.asarray(faces, np.int64)
    if len(row_face) != F:
        return _no_rows()
    ints = np.asarray(face_int, np.int64)[:, row_face].T
    pre = np.zeros((F + 1, 6), np.int64)
    pre[1:] = np.cumsum(ints, axis=0)
    return CentralRows(np.asarray(sides, np.int64), np.asarray(rows, np.int64), row_face, _c(np.asarray(ij, float)),
                       _c(np.asarray(fits, float)), _c(np.asarray(devs, float)), pre, _c(alloc[:, row_face].T),
                       _c(ints))


# ---------------------------------------------------------------- noise
NOISE_CODES = {"replace": 0, "flip": 1, "held": 2, "burst": 3}


def flip_probs(bits: int, p: float, f: float | None = None) -> np.ndarray:
    """(2^bits,) probability of each mask when each bit is in it independently with probability
    f (default p/2: the bits a replacement flips, each replaced w.p. p)."""
    f = 0.5 * p if f is None else f
    weight = np.array([bin(m).count("1") for m in range(1 << bits)])
    return f**weight * (1 - f) ** (bits - weight)


def alias_table(prob: np.ndarray):
    """Walker/Vose alias table (threshold (n,), alias (n,)) for a distribution over 0..n-1."""
    prob = np.asarray(prob, float)
    n = len(prob)
    top = prob.max() if n else 0.0
    if not top > 0:                     # underflow (P ~ 1e-300): any valid table; never consulted
        prob = np.ones(n)
        top = 1.0
    prob = prob / top                   # largest entry 1: no overflow for subnormal probabilities
    scaled = prob * (n / prob.sum())
    thr, alias = np.ones(n), np.arange(n, dtype=np.int64)
    small = [i for i in range(n) if scaled[i] < 1.0]
    large = [i for i in range(n) if scaled[i] >= 1.0]
    while small and large:
        s_, l_ = small.pop(), large.pop()
        thr[s_], alias[s_] = scaled[s_], l_
        scaled[l_] -= 1.0 - scaled[s_]
        (small if scaled[l_] < 1.0 else large).append(l_)
    return thr, alias


def alias_words(prob: np.ndarray, bits: int) -> np.ndarray:
    """A Walker table over 2^bits columns for a 64-bit random word x (:func:`alias_table` of prob,
    padded with zero-probability columns to 2^bits), one word per column: threshold << bits | alias.  The
    draw: column c = x >> (64 - bits); c if the low 64 - bits bits of x are below the threshold,
    else the alias.  Each column's threshold is exact to 2^-(64 - bits) (bits <= 12)."""
    n = 1 << bits
    p = np.zeros(n)
    p[:len(prob)] = prob
    thr, alias = alias_table(p)
    scale = 2.0 ** (64 - bits)
    t = np.minimum(np.floor(thr * scale), scale - 1).astype(np.uint64)    # fits 64 - bits bits
    t[thr >= 1.0] = np.uint64(2**(64 - bits) - 1)
    full = thr >= 1.0
    alias = np.where(full, np.arange(n), alias)                  # a full column: its alias is itself
    return ((t << np.uint64(bits)) | alias.astype(np.uint64)).astype(np.uint64)


def or_combine(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distribution of x | y for independent x ~ a, y ~ b (both over 0..size-1)."""
    size = len(a)
    idx = np.arange(size)
    out = np.zeros(size)
    np.add.at(out, (idx[:, None] | idx[None, :]).ravel(), np.outer(a, b).ravel())
    return out


def or_power(q: np.ndarray, n: int) -> np.ndarray:
    """Distribution of the OR of n i.i.d. bit masks with distribution q (2^M,), by squaring."""
    result = np.zeros(len(q))
    result[0] = 1.0
    base = q.astype(float)
    while n:
        if n & 1:
            result = or_combine(result, base)
        n >>= 1
        if n:
            base = or_combine(base, base)
    return result


def _cdf(prob: np.ndarray) -> np.ndarray:
    c = np.cumsum(prob)
    c = c / c[-1]
    c[-1] = 1.0
    return c


def uniform_threshold(p: float) -> np.uint64:
    """The integer t with ``uniform < p`` exactly when the uniform's 53 bits are ``< t``.

    A stream's uniform is ``bits * 2**-53`` (:func:`mhpsim.engine.rng.uniforms`), exact in
    float64, and p * 2**53 is exact too (a power-of-two scaling), so bits < p * 2**53 iff
    bits < ceil(p * 2**53).  Clamped to [0, 2**53]."""
    if not p > 0.0:
        return np.uint64(0)
    return np.uint64(min(math.ceil(p * 9007199254740992.0), 9007199254740992))


#: A module's probability of being changed by sensor noise from which every surface module is
#: evaluated in turn instead of listing the changed ones as exceptions (``Noise.dense``; measured
#: on the 10^3 box, ``benchmarks/bench_noise.py``; the same trials either way).
DENSE_HIT_PROB = 0.1


def _surface(robot: Robot, sense: Sense, surf: np.ndarray):
    """(surf_mod (S,) grouped by class, then (dense_pos (N,), dense_ptr (K + 1,), dir_ptr, dir_pos,
    dir_cell, dir_face, dir_step) of :class:`Noise`)."""
    surf = np.asarray(surf, np.int64)
    K = len(sense.cls_code)
    surf = surf[np.argsort(sense.mod_class[surf], kind="stable")]
    pos = np.full(robot.n_modules, -1, np.int64)
    pos[surf] = np.arange(len(surf))
    ptr = np.zeros(K + 1, np.int64)
    np.add.at(ptr, sense.mod_class[surf] + 1, 1)
    cells = np.asarray(robot.cells, np.int64)
    rel = cells - cells.min(axis=0) if len(cells) else cells
    # the actuated faces by direction, then by their module's place (a module with an actuated face
    # has an outer face, so it is in surf)
    face_mod, face_bit = faces_of(robot)
    order = np.lexsort((pos[face_mod], face_bit))
    dir_ptr = np.zeros(robot.n_faces + 1, np.int64)
    np.add.at(dir_ptr, face_bit + 1, 1)
    with np.errstate(over="ignore"):
        step = order.astype(np.uint64) * GOLDEN         # modulo 2^64, as in the kernels
    return _c(surf), (_c(pos), _c(np.cumsum(ptr)), _c(np.cumsum(dir_ptr)), _c(pos[face_mod][order]),
                      _c(rel[face_mod[order]].T, np.int64), _c(order, np.int64), _c(step, np.uint64))


def noise_tables(robot: Robot, ctl, params, sense: Sense, every_module: bool = False) -> Noise:
    """``every_module``: draw every module's sensor noise one by one (controllers with state: an
    interior module's noisy readings change its own state, so their lines' OR has no fixed law)."""
    nf = robot.n_faces
    ps, pa = float(params.sensor_noise), float(params.actuation_noise)
    model = NOISE_CODES[params.noise_model]
    full = (1 << nf) - 1
    interior = np.nonzero(sense.cls_code == full)[0]
    # burst: every module, interior ones too, keeps its own state (surf_mod: all of them)
    int_class = int(interior[0]) if len(interior) and not every_module and params.noise_model != "burst" else -1
    surf = np.nonzero(sense.mod_class != int_class)[0] if int_class >= 0 else np.arange(robot.n_modules)
    surf, dense_tables = _surface(robot, sense, surf)
    if ps == 0 or not getattr(ctl, "uses_sensors", True) or getattr(ctl, "kind", "") != "boolean":
        # sensor noise off: the sampler's tables are empty (never read)
        return Noise(model, int(params.hold_steps), 0.0, pa, nf, 0, np.zeros(0, np.uint64),
                     surf, -1, np.zeros(0), uniform_threshold(pa), uniform_threshold(0.5 * pa), False,
                     *dense_tables)
    bits = 2 * nf if params.contact_noise else nf
    shift = 0 if params.contact_noise else nf
    # per-step flip masks (replace: each bit flips w.p. P/2; flip: w.p. P) or, held, the mask of
    # faulty sensors (each w.p. P), whose values the kernel draws separately
    probs = flip_probs(bits, ps, ps if model in (1, 2, 3) else None)
    # interior modules read c = 1, d = 0 whatever the pose: their lines' OR has one law per step
    # (replace, flip) or per trial (held: a faulty sensor reads 1 w.p. P/2, as a replaced one)
    int_probs = flip_probs(bits, ps, ps if model == 1 else None)
    words = alias_words(probs, bits)
    int_cdf = np.ones(1)
    if int_class >= 0:
        q = np.zeros(1 << ctl.num_lines)
        code = int(sense.cls_code[int_class])          # interior faces never see the goal: d = 0
        # the lines over (c, d): a controller whose state copies its lines has them apart
        lt = ctl.memory_tables[0] if line_memory_of(ctl) else ctl.line_table
        for e, pe in enumerate(int_probs):
            q[int(lt[code ^ (e << shift)])] += pe
        int_cdf = _cdf(or_power(q, int(sense.cls_count[int_class])))
    return Noise(model, int(params.hold_steps), ps, pa, shift, bits,
                 _c(words, np.uint64), surf, int_class, _c(int_cdf), uniform_threshold(pa), uniform_threshold(0.5 * pa),
                 bool(not every_module and 1.0 - probs[0] ** (int(params.hold_steps) if model == 3 else 1)
                      >= DENSE_HIT_PROB),
                 *dense_tables)


# ---------------------------------------------------------------- goal motion
def motion_tables(motion, dim: int, dt: float) -> Motion:
    """The engine's form of a :class:`mhpsim.model.goal.GoalMotion` for a robot of dimension dim."""
    from mhpsim.model.goal import CODES
    direction = np.zeros(3) if motion.direction is None else np.array(motion.direction, float)
    random_direction = motion.kind == "random-walk" or (motion.kind == "linear" and motion.direction is None)
    e1 = np.array([1.0, 0.0, 0.0])
    e2 = np.array([0.0, 1.0, 0.0]) if motion.plane == "xy" else np.array([0.0, 0.0, 1.0])
    omega = 2.0 * math.pi / motion.period if motion.kind == "circle" else 0.0
    wp = np.array(motion.waypoints, float).reshape(-1, 3)
    delta = motion.turn_angle(dim, dt)
    return Motion(int(CODES[motion.kind]), float(motion.speed), _c(direction), bool(random_direction),
                  float(motion.radius), float(omega), e1, e2, math.cos(delta), math.sin(delta), _c(wp))


# ---------------------------------------------------------------- the plan
def _notice_compile(kernel) -> None:
    """One line on a terminal's stderr when a kernel is about to be compiled (first use after
    an install: Numba then caches it on disk)."""
    import sys
    if kernel.overloads or not sys.stderr.isatty():     # (``signatures`` hashes every type: 0.1 ms a call)
        return
    try:
        index = kernel._cache._cache_file._index_path
    except AttributeError:          # another Numba version: say nothing rather than guess
        return
    if not os.path.exists(index):
        print("mhpsim: compiling the engine on first use (5 s to a minute, once per kind of run; cached afterwards)",
              file=sys.stderr, flush=True)



class Physics:
    """The controller-free part of a plan: body, drag, geometry, sensing, goal motion
    (shared by :class:`Plan` and the learning environments, :mod:`mhpsim.envs`)."""

    def __init__(self, robot: Robot, params):
        params.check_distance(robot)
        params.check_step(robot)
        self.robot, self.params = robot, params
        self.substeps = auto_substeps(robot, params)
        per_face = face_wrenches(robot, params)
        self.per_face = per_face
        goal = _c(params.goal_motion.start(params.distance), float)
        self.motion = motion_tables(params.goal_motion, robot.dim, params.dt)
        self.body = Body(int(robot.dim), float(1.0 / robot.mass), _c(robot.inertia, float), _c(robot.inertia_inv, float),
                         int(self.substeps), float(params.dt / self.substeps), float(params.dt), int(params.n_steps),
                         goal, float(params.goal_radius), bool(params.quasi_static))
        self.drag = drag_rectangles(robot)._replace(dcoef=float(-0.5 * RHO * params.drag * robot.face_area))
        eye = np.eye(6)
        from mhpsim.physics.drag import drag_wrench
        self.axis_res = _c(np.maximum(-np.diag(drag_wrench(robot, params.drag, eye[:, :3], eye[:, 3:])), 1e-300))
        self.geometry = geometry(robot)
        self.sense = sense_tables(robot)
        self.n_faces = len(per_face)

    def new_out(self, B: int) -> Out:
        W = len(self.motion.waypoints) if self.params.goal_motion.kind == "waypoints" else 0
        return Out(np.zeros(B, np.int64), np.zeros(B, np.bool_), np.zeros(B), np.zeros(B, np.int64),
                   np.zeros((B, 3)), np.zeros(B, np.int64), np.zeros(B, np.int64), np.full((B, W), -1, np.int64))


class Plan(Physics):
    """Everything the engine needs for one (robot, controller, params)."""

    def __init__(self, robot: Robot, controller, params):
        if controller.dim != robot.dim:
            raise MhpsimError(f"controller {controller.name} is {controller.dim}D but the robot {robot.name} "
                              f"is {robot.dim}D")
        self.kind = getattr(controller, "kind", None)
        if self.kind not in ("boolean", "centralized"):
            raise MhpsimError(f"controller {getattr(controller, 'name', controller)!r} has no engine kind "
                              f"(expected a Boolean or the centralized controller)")
        super().__init__(robot, params)
        self.controller = controller
        per_face = self.per_face
        if self.kind == "boolean" and not controller.reactive and line_memory_of(controller) is None:
            self.kind = "stateful"
        self.noise = noise_tables(robot, controller, params, self.sense, every_module=self.kind == "stateful")
        if self.kind == "boolean":
            self.control = controller_tables(boolean_tables, robot, controller, per_face, self.sense)
        elif self.kind == "stateful":
            self.control = controller_tables(state_tables, robot, controller, per_face, self.sense)
            if params.contact_noise:                # noisy contact bits: every class can drive every line
                c = self.control
                self.control = c._replace(cls_live=np.ones_like(c.cls_live), pumps_by_class=False,
                                          rel_in=np.full_like(c.rel_in, (1 << (2 * robot.n_faces)) - 1),
                                          rel_state=np.full_like(c.rel_state, (1 << controller.num_state) - 1),
                                          cls_lines=np.full_like(c.cls_lines, (1 << controller.num_lines) - 1))
            c = self.control
            self.control = c._replace(by_words=words_mode(c, params), slot_noise=self.noise.dense_pos[c.slot_noise])
        else:
            self.control = controller_tables(central_tables, robot, controller, per_face)
        self.burst_bits = (2 * robot.n_faces if params.contact_noise else robot.n_faces) \
            if params.noise_model == "burst" else 0

    @property
    def table_only(self) -> bool:
        """Whether every module reads as its contact class at every step: a Boolean controller with
        a class table on a robot without occludable faces (a box), without noise."""
        return (self.kind == "boolean" and bool(self.control.has_table) and len(self.sense.occ_mod) == 0
                and self.noise.ps == 0.0 and self.noise.pa == 0.0)

    def kernel_for(self, stride: int = 0):
        """The trial kernel of this plan for a run recorded every ``stride`` steps (0: none):
        :func:`~mhpsim.engine.kernels.run_table` for a table-only plan with dynamics, no recording and no
        drag columns (a box), ``run_table_static`` if its goal stays (the smallest kernels to compile;
        the same trials as run_boolean's table path; they take the views :data:`TableSense`, :data:`TableControl`
        and :data:`TableWork`, :meth:`run`),
        else run_boolean, run_central or :func:`~mhpsim.engine.stateful.run_stateful`."""
        from mhpsim.engine import kernels
        if self.kind == "stateful":
            from mhpsim.engine import stateful
            return stateful.run_stateful
        if self.kind == "centralized":
            return kernels.run_central
        if stride <= 0 and self.table_only and not self.body.quasi_static and self.drag.col_ptr[-1] == 0:
            return kernels.run_table_static if self.motion.kind == kernels.STATIC else kernels.run_table
        return kernels.run_boolean

    def new_works(self) -> tuple:
        """The scratch of one thread (the kernel's ``work`` and, with state, ``sw`` arguments)."""
        w = new_work(self.robot, self.sense, self.burst_bits, memory_init(self.controller))
        return (w, new_state_work(self.robot, self.sense, self.controller, self.control)) \
            if self.kind == "stateful" else (w,)

    def new_rec(self, B: int, stride: int, faces: bool = True) -> Rec:
        """The recording arrays for B trials every ``stride`` steps (0: none); without ``faces``,
        pumps and d have no columns (poses only)."""
        if stride <= 0:
            z = np.zeros((0, 0), np.bool_)
            return Rec(0, z, np.zeros((0, 0, 3)), np.zeros((0, 0, 4)), np.zeros((0, 0, 3)), np.zeros((0, 0, 3)),
                       np.zeros((0, 0, 0), np.bool_), np.zeros((0, 0, 0), np.bool_), np.zeros((0, 0, 0), np.bool_),
                       np.zeros((0, 0, 3)))
        T = self.params.n_steps // stride + 1
        F, M = (self.n_faces if faces else 0), self.controller.num_lines
        return Rec(int(stride), np.zeros((B, T), np.bool_), np.full((B, T, 3), np.nan), np.full((B, T, 4), np.nan),
                   np.full((B, T, 3), np.nan), np.full((B, T, 3), np.nan), np.zeros((B, T, F), np.bool_),
                   np.zeros((B, T, F), np.bool_), np.zeros((B, T, M), np.bool_), np.full((B, T, 3), np.nan))

    def run(self, seed: int, trials: np.ndarray, q0: np.ndarray, threads: int | None = None, stride: int = 0,
            faces: bool = True):
        """(Out, Rec) for the trials (indices (B,), initial quaternions (B, 4)), recorded every
        ``stride`` steps (0: not), each face's pump and reading too with ``faces``."""
        B = len(trials)
        out, rec = self.new_out(B), self.new_rec(B, stride, faces)
        trials = np.array(trials, dtype=np.int64, order="C", copy=True)
        q0 = np.array(q0, dtype=float, order="C", copy=True)
        kernel = self.kernel_for(stride)
        _notice_compile(kernel)
        args = (self.body, self.motion, self.drag, self.axis_res, self.geometry, self.sense, self.control, self.noise)
        from mhpsim.engine import kernels
        table = kernel is kernels.run_table or kernel is kernels.run_table_static

        def work(a, b):
            sl = Out(*(o[a:b] for o in out))
            if table:           # run_boolean's arguments less axis_res, noise and rec; the scratch it reads
                kernel(self.body, self.motion, self.drag, self.geometry, view(TableSense, self.sense),
                       view(TableControl, self.control), table_work(self.new_works()[0]), np.uint64(seed),
                       trials[a:b], q0[a:b], sl)
                return
            rs = rec if rec.stride == 0 else Rec(rec.stride, *(r[a:b] for r in rec[1:]))
            kernel(*args, *self.new_works(), np.uint64(seed), trials[a:b], q0[a:b], sl, rs)

        n = min(threads or default_threads(), B)
        if n <= 1:
            work(0, B)
        else:       # small slices so that long and short trials balance across threads
            size = max(1, math.ceil(B / (4 * n)))
            with ThreadPoolExecutor(n) as ex:
                list(ex.map(lambda a: work(a, min(a + size, B)), range(0, B, size)))
        return out, rec
