"""Field tables of the core's fixed-layout records; every index, code and offset is generated
here, so each order is written once. Numba kernels read them as compile-time globals.

- Record tables: a record is a row of float64; an entry is (name, unit, description) or,
  for a coded field, (name, unit, description, choices). Field ``name`` of table ``T`` has
  the index ``T_NAME`` (``P_PEN``); a coded field's choice ``c`` the code ``T_NAME_C``
  (``B_KIND_WHEELSET``; '-' and ' ' become '_'). ``choices(table, name)`` gives the choice
  names: the same tuple feeds argparse ``choices``, the pydantic ``Literal`` and, through
  ``code()``, the model the kernels read. Kernels compare codes as ints, never as floats.
- Sized tables lay out a block: entries (name, size, unit, description), offsets ``T_NAME``
  and the total ``N_T`` (the per-wheel scratch, ``SCR``).
- Line tables lay out int64 words shared between processes: groups of entries, each group
  on whole 64-byte lines (``lines``), so words written by different processes never share a
  cache line (the control segment, the rings, the seqlocks, the supervisor's words).
- NamedTuples: ``ModelArrays``, the model the kernels take (``M.adr`` compiles like an
  index), and ``Pair``, a wheel and its rail profile on their grids (what the search reads).

``fields.pyi`` is generated from this module (``stub()``; a test checks it is current) so
editors and type checkers see the generated names.
"""

from typing import NamedTuple

import numpy as np

# One contact patch of one wheel, in the wheel's side-local frame (x forward, y toward the
# field side of that wheel, z up; for a right wheel this is the mirror of the track frame).
PATCH_FIELDS = (
    ("pen", "m", "normal penetration (approach) that loads the patch, > 0 in contact; "
                 "limited by geometry.zone_split next to a deeper neighbour"),
    ("gap", "m", "vertical gap wheel-rail at the deepest point, < 0 when in contact"),
    ("y_rail", "m", "lateral contact position in rail-profile coordinates"),
    ("z_rail", "m", "rail surface height at the contact, rail-profile coordinates"),
    ("z_wheel", "m", "height of the wheel's undeformed surface at the contact (rail coords)"),
    ("y_wheel", "m", "lateral contact position in wheel-profile coordinates (taping line = 0)"),
    ("x", "m", "longitudinal position of the contact relative to the wheel centre (yaw lead)"),
    ("angle", "rad", "contact angle (rail surface slope), > 0 toward the flange"),
    ("slope", "-", "tan(angle): the rail's slope there, minus the gap's lateral slope dG/dy"),
    ("radius", "m", "rolling radius: distance from the axle to the contact point"),
    ("k_wx", "1/m", "wheel principal curvature along the rolling direction (convex > 0)"),
    ("k_wy", "1/m", "wheel principal curvature across the profile (convex > 0)"),
    ("k_ry", "1/m", "rail principal curvature across the profile (convex > 0)"),
    ("hz_a", "m", "Hertz semi-axis along x at 1 N and E* = 1 Pa (scales as (N/E*)^(1/3))"),
    ("hz_b", "m", "Hertz semi-axis across at 1 N and E* = 1 Pa"),
    ("hz_d", "m", "Hertz approach at 1 N and E* = 1 Pa (scales as (N/E*)^(2/3))"),
    ("hill", "m", "vertical gap at the highest point between this patch and the previous one "
                  "toward the flange (1 m: none)"),
)
N_PATCH = len(PATCH_FIELDS)
MAX_PATCHES = 3

# Per-wheel pose relative to its rail, side-local frame (input of the search).
POSE_FIELDS = (
    ("x", "m", "longitudinal position of the wheel centre"),
    ("y", "m", "lateral position of the wheel centre (taping-line plane) from the rail origin"),
    ("z", "m", "height of the wheel centre above the rail-profile origin"),
    ("roll", "rad", "roll of the axle, > 0 lifts the field side"),
    ("yaw", "rad", "yaw of the axle about z"),
)
N_POSE = len(POSE_FIELDS)


# Tangential-law and friction parameters of one contact (a row of float64).
LAW_FIELDS = (
    ("law", "-", "tangential law (simrt.core.creep.tangential)",
     ("kalker", "kalker-she", "fastsim", "polach")),
    ("mu0", "-", "friction coefficient (static, or at zero slip velocity)"),
    ("mu_a", "-", "falling friction: mu_inf / mu0 (1: constant friction)"),
    ("mu_b", "s/m", "falling friction: exponential decay with slip velocity"),
    ("friction", "-", "falling friction mu0 [(1-A) exp(-B w) + A], or mu(w) from the "
                      "friction table", ("falling", "table")),
    ("g_mod", "Pa", "combined shear modulus"),
    ("nu", "-", "Poisson ratio"),
    ("e_star", "Pa", "combined modulus E* of the Hertz contact"),
    ("damping", "N s/m", "viscous normal damping on the approach rate (seed 000: 1e4)"),
    ("v_reg", "m/s", "low-speed regularisation of the creepages"),
    ("fastsim_nx", "-", "FASTSIM elements along the rolling direction"),
    ("fastsim_ny", "-", "FASTSIM strips across"),
    ("polach_ka", "-", "Polach reduction in the adhesion area"),
    ("polach_ks", "-", "Polach reduction in the slip area"),
    ("adh_mu_low", "-", "degraded adhesion: friction factor at no recovery (1: off)"),
    ("adh_e_rec", "J", "degraded adhesion: dissipated energy for 63 % recovery"),
    ("model", "-", "normal contact per patch: one Hertz ellipse, or strips solved by ANALYN "
                   "(Sichani et al. 2014) or KPEC (Kik-Piotrowski, CONTACT's ellipse "
                   "correction); simrt.core.strips", ("hertz", "analyn", "kpec")),
    ("strip", "m", "strip width across the rolling direction along the surface (non-Hertzian "
                   "models; on the wheel's node grid, finer on steep flanks)"),
    # wear (simrt.core.wearlaw): a law per contact element, accumulated at each step's stage 0
    ("wear", "-", "wear law per contact element: off, Archard with the KTH wear map (Jendel "
                  "2002), USFD T-gamma (Lewis et al. 2010), frictional energy (seed 002)",
     ("off", "archard", "usfd", "energy")),
    ("wear_k1", "-", "Archard: k at slip speed below wear_v1 (KTH region mild)"),
    ("wear_k2", "-", "Archard: k at slip speed wear_v1..wear_v2 (KTH region severe)"),
    ("wear_k3", "-", "Archard: k at slip speed above wear_v2 (KTH region mild, oxidative)"),
    ("wear_k4", "-", "Archard: k above the pressure wear_p * wear_h (KTH region seizure)"),
    ("wear_v1", "m/s", "Archard: first slip-speed border of the KTH map"),
    ("wear_v2", "m/s", "Archard: second slip-speed border of the KTH map"),
    ("wear_p", "-", "Archard: pressure border of the KTH map over the hardness"),
    ("wear_h", "Pa", "Archard: hardness of the worn steel"),
    ("usfd_t1", "Pa", "USFD: first border of T-gamma per area (mild | severe)"),
    ("usfd_t2", "Pa", "USFD: second border (severe | catastrophic)"),
    ("usfd_a1", "kg/(m m2 Pa)", "USFD: wear rate per T-gamma/A below usfd_t1"),
    ("usfd_k2", "kg/(m m2)", "USFD: constant wear rate between the borders"),
    ("usfd_a3", "kg/(m m2 Pa)", "USFD: slope above usfd_t2"),
    ("usfd_b3", "kg/(m m2)", "USFD: intercept above usfd_t2"),
    ("wear_rho", "kg/m3", "density of the steel (mass to volume)"),
    ("wear_ce", "m3/J", "frictional energy: worn volume per dissipated energy"),
    ("wear_rail", "-", "1: accumulate the rail's wear too"),
    ("wear_nx", "-", "Hertz patches: FASTSIM elements along x of the wear pass"),
    ("wear_ny", "-", "Hertz patches: FASTSIM strips across of the wear pass"),
    ("low_speed", "-", "creep-stiff wheelset modes faster than the step: bounded to it "
                       "(simrt.core.stiff), or left to the explicit method",
     ("bounded", "explicit")),
)
N_LAW = len(LAW_FIELDS)

# Result of one contact patch: normal and tangential forces, creepages, ellipse, wear
# numbers. Forces are those of the rail on the wheel in the patch's contact frame
# (t_x, t_y, n), see simrt.core.creep.
FORCE_FIELDS = (
    ("fn", "N", "normal force"),
    ("fx", "N", "longitudinal tangential force"),
    ("fy", "N", "lateral tangential force in the contact plane"),
    ("mz", "N m", "spin moment about the normal"),
    ("xi", "-", "longitudinal creepage"),
    ("eta", "-", "lateral creepage"),
    ("phi", "1/m", "spin creepage"),
    ("a", "m", "ellipse semi-axis along x"),
    ("b", "m", "ellipse semi-axis across"),
    ("pmax", "Pa", "maximum Hertz pressure"),
    ("mu", "-", "friction coefficient used"),
    ("slip", "m/s", "rigid slip speed"),
    ("power", "W", "frictional power dissipated in the patch"),
    ("tgamma", "N", "T-gamma wear number Fx xi + Fy eta"),
    ("status", "-", "bit flags: 1 a/b or nu clamped, 2 NaN input, 4 bad parameter"),
)
N_FORCE = len(FORCE_FIELDS)

# One strip of a non-Hertzian patch (simrt.core.strips), side-local like PATCH_FIELDS: the
# strip's geometry at its wheel node, its normal solution and its share of the tangential
# one; the pressure along x is p0 sqrt(1 - ((x - x) / half)^2). Kept per wheel in its
# scratch (stage 0 in Data), the fields wear integrates.
STRIP_FIELDS = (
    ("eta", "m", "lateral position on the wheel profile (a wheel node: the strip grid)"),
    ("y", "m", "lateral position on the rail profile"),
    ("z", "m", "rail surface height"),
    ("zw", "m", "wheel's undeformed surface height"),
    ("x", "m", "strip centre along x relative to the wheel centre (the contact locus)"),
    ("radius", "m", "rolling radius"),
    ("angle", "rad", "the strip's own contact angle (rail slope)"),
    ("slope", "-", "tan(angle)"),
    ("h", "m", "undeformed gap along the strip's normal, < 0 interpenetrating"),
    ("s", "m", "arc length across the region from its first strip"),
    ("ds", "m", "strip width along the surface"),
    ("a_curv", "1/m", "relative curvature along x (A)"),
    ("b_curv", "1/m", "relative curvature across, from the gap's second difference (B)"),
    ("half", "m", "half-length of the strip in contact (0: none)"),
    ("p0", "Pa", "peak pressure of the strip"),
    ("fn", "N", "normal force of the strip"),
    ("fx", "N", "longitudinal tangential force of the strip"),
    ("fy", "N", "lateral tangential force of the strip (region's tangent plane)"),
    ("slip", "-", "share of the strip's elements in slip"),
    ("tgamma", "N", "T-gamma of the strip: fx wx + fy wy at its rigid slip (FASTSIM only)"),
    ("wear", "m", "removed depth per passage through the patch (wear on, stage 0)"),
)
N_STRIP = len(STRIP_FIELDS)
MAX_STRIPS = 200  # per wheel; a wheel that needs more coarsens its strips (STATUS coarse)
STRIP_MINIMA = 32  # local minima per region given their own depth (strips._depths)
# a wheel's strip storage: the strips, then the depth scratch, the minima and the regions
N_STRIP_WORK = MAX_STRIPS * N_STRIP + MAX_STRIPS + 4 * STRIP_MINIMA + 4 * MAX_PATCHES


# ---- multibody model (rows of float64 in the Model; integer-valued fields stored as floats)

BODY_FIELDS = (
    ("kind", "-", "the carbody (vehicle reference), a bogie, a wheelset, or a frame (moves "
                  "with the track frame at the vehicle speed, no degrees of freedom)",
     ("carbody", "bogie", "wheelset", "frame")),
    ("mass", "kg", "mass"),
    ("ixx", "kg m2", "roll inertia"),
    ("iyy", "kg m2", "pitch inertia (wheelset: spin inertia)"),
    ("izz", "kg m2", "yaw inertia"),
    ("x_nom", "m", "longitudinal position ahead of the vehicle reference point"),
    ("z_nom", "m", "centre-of-mass height above the top-of-rail plane"),
    ("wheelset", "-", "index in the wheelset table, -1 if none"),
    ("state", "-", "offset of its 12 states (q6, v6) in the state vector, -1 for a frame"),
)
N_BODY = len(BODY_FIELDS)

# the 6 coordinates of a body relative to its track frame (wheelset: pitch = spin angle)
DOF_FIELDS = (("x", "m", "longitudinal"), ("y", "m", "lateral"), ("z", "m", "vertical"),
              ("roll", "rad", "roll"), ("pitch", "rad", "pitch"), ("yaw", "rad", "yaw"))

WHEELSET_FIELDS = (
    ("body", "-", "body index"),
    ("kind_l", "-", "wheel-profile kind of the left wheel (pair on rail section 0)"),
    ("kind_r", "-", "wheel-profile kind of the right wheel"),
    ("brake_gain", "N m/Pa", "brake torque per brake-cylinder pressure"),
    ("brake_reg", "rad/s", "spin rate below which the brake torque is regularised"),
    ("p_state", "-", "offset of the brake-cylinder pressure state, -1: pressure is an input"),
    ("e_state", "-", "offset of the two degraded-adhesion energy states (left, right)"),
    ("t_state", "-", "offset of the lateral track-mass states (y, vy), -1: rigid track"),
    ("t_mass", "kg", "lateral track mass under the wheelset (seed 002)"),
    ("t_stiff", "N/m", "lateral track stiffness"),
    ("t_damp", "N s/m", "lateral track damping"),
    ("reaction", "-", "body taking the brake and traction reaction torques, -1 none"),
)
N_WHEELSET = len(WHEELSET_FIELDS)

PAIR_FIELDS = (
    ("w_y0", "m", "wheel profile grid start"), ("w_dy", "m", "wheel profile grid step"),
    ("r_y0", "m", "rail profile grid start"), ("r_dy", "m", "rail profile grid step"),
    ("r0", "m", "nominal rolling radius"), ("b", "m", "wheelset centre to the taping line"),
    ("y_rail0", "m", "rail-profile origin from the track centre (side-local)"),
    ("z_rail0", "m", "rail-profile origin height"),
    ("z_ref", "m", "table build height of the wheel centre (side-local)"),
)
N_PAIR = len(PAIR_FIELDS)

SUSP_FIELDS = (
    ("type", "-", "spring-damper per axis, bump stop (lateral), yaw damper with series "
                  "stiffness (longitudinal), anti-roll bar (roll), dry friction per axis",
     ("spring_damper", "bump_stop", "yaw_damper", "anti_roll_bar", "dry_friction")),
    ("body_i", "-", "first body (the element frame is its frame)"),
    ("body_j", "-", "second body"),
    ("pix", "m", ""), ("piy", "m", ""), ("piz", "m", "attachment on body i (body axes)"),
    ("pjx", "m", ""), ("pjy", "m", ""), ("pjz", "m", "attachment on body j (body axes)"),
    ("kx", "N/m", ""), ("ky", "N/m", ""), ("kz", "N/m", "stiffness per axis"),
    ("cx", "N s/m", ""), ("cy", "N s/m", ""), ("cz", "N s/m", "damping per axis"),
    ("p1", "-", "type 1: clearance (m); 2: series stiffness (N/m); 3: roll stiffness "
                "(N m/rad); 4: friction force x (N)"),
    ("p2", "-", "type 1: stop stiffness (N/m); 2: damping (N s/m); 4: friction force y (N)"),
    ("p3", "-", "type 4: friction force z (N); others: regularising speed (m/s)"),
    ("d0x", "m", ""), ("d0y", "m", ""), ("d0z", "m", "free offset (preload) per axis"),
    ("state", "-", "offset of the internal state (yaw damper), -1 none"),
)
N_SUSP = len(SUSP_FIELDS)

TRACK_FIELDS = (
    ("x", "m", "centreline x in the fixed frame"), ("y", "m", "centreline y, fixed frame"),
    ("heading", "rad", "heading of the centreline"), ("curv", "1/m", "curvature (> 0 left)"),
    ("dcurv", "1/m2", "d curvature / ds"),
    ("cant", "rad", "roll of the track frame (ISO, > 0 lifts the left rail)"),
    ("dcant", "rad/m", "d cant / ds"), ("ddcant", "rad/m2", "d2 cant / ds2"),
    ("align", "m", "alignment irregularity (lateral, both rails)"), ("dalign", "-", ""),
    ("level", "m", "vertical irregularity (both rails)"), ("dlevel", "-", ""),
    ("cross", "m", "cross-level irregularity (left minus right rail height)"),
    ("dcross", "-", ""),
    ("gauge", "m", "gauge deviation (both rails outward by half)"), ("dgauge", "-", ""),
    ("section", "-", "rail section index"),
    ("low_adhesion", "-", "1 inside a degraded-adhesion zone"),
)
N_TRACK = len(TRACK_FIELDS)

# model scalars (one row)
SCALAR_FIELDS = (
    ("gravity", "m/s2", "gravitational acceleration"),
    ("speed_mode", "-", "the speed is a state, or prescribed (stability runs)",
     ("state", "prescribed")),
    ("contact_mode", "-", "online search, or table lookup (online where it can't answer)",
     ("online", "table")),
    ("prominence", "m", "patch merging hill of the search"),
    ("table_jump", "-", "table cells with a contact jump: the online search, or the nearest "
                        "node", ("search", "nearest")),
    ("t_s0", "m", "track table start"), ("t_ds", "m", "track table step"),
    ("p_fill", "s", "brake cylinder fill time constant"),
    ("p_vent", "s", "brake cylinder vent time constant"),
    ("v_fric", "m/s", "regularising speed of dry friction"),
    ("climb_roll", "rad", "derailment limit: wheelset roll relative to the track"),
    ("climb_lat", "m", "derailment limit: wheelset lateral displacement from the aligned "
                         "track centre, beyond half the gauge widening"),
    ("resist", "N", "running resistance against the motion (constant part)"),
    ("method", "-", "integrator (simrt.core.integrate.TABLEAUS)", ("rk4", "dopri5")),
    ("n_kinds", "-", "wheel-profile kinds: pair = rail section x n_kinds + kind"),
    ("dt", "s", "time step"),
    ("contact_stages", "-", "contact search or lookup at every integrator stage; at the "
                            "step's first stage, carried to the later stages to first order; "
                            "or once the wheel has moved from the last search's pose, carried "
                            "until then", ("every", "first", "moved")),
)
N_SCALAR = len(SCALAR_FIELDS)

# ---- Data buffer: per-entity records and the address table of its blocks

AXLE_IN_FIELDS = (
    ("wsp", "-", "WSP valve command", ("apply", "hold", "vent")),
    ("traction", "N m", "traction torque request"),
    ("p_meas", "Pa", "measured brake-cylinder pressure (pressure-input mode)"),
    ("ecu_valid", "-", "1 while the bridge has fresh ECU commands for this axle; 0: stale "
                       "or missing, the commands above are the safe values"),
)
N_AXLE_IN = len(AXLE_IN_FIELDS)
GLOBAL_IN_FIELDS = (("brake_demand", "Pa", "brake-cylinder pressure demand"),
                    ("speed_set", "m/s", "prescribed speed (speed_mode 1)"),
                    ("traction_demand", "N m", "driver's traction demand per motored axle, "
                                               "sent to the traction ECU (not used here)"))
N_GLOBAL_IN = len(GLOBAL_IN_FIELDS)

WHEEL_OUT_FIELDS = (
    ("q", "N", "vertical wheel force (track-plane normal)"),
    ("y", "N", "lateral wheel force in the track plane (on the wheel, toward its field side)"),
    ("fx", "N", "longitudinal force on the wheel"),
    ("yq", "-", "Y/Q, Y toward the flange positive"),
    ("nadal", "-", "Nadal limit (tan d - mu)/(1 + mu tan d) of the flange-most patch"),
    ("xi", "-", "longitudinal creepage of the main patch"),
    ("eta", "-", "lateral creepage of the main patch"),
    ("phi", "1/m", "spin creepage of the main patch"),
    ("tgamma", "N", "T-gamma summed over the patches"),
    ("power", "W", "frictional power summed over the patches"),
    ("npatch", "-", "patches in contact"),
    ("angle", "rad", "contact angle of the flange-most patch"),
)
N_WHEEL_OUT = len(WHEEL_OUT_FIELDS)
AXLE_OUT_FIELDS = (
    ("omega", "rad/s", "spin rate"), ("speed", "m/s", "circumferential speed r0 omega"),
    ("slip", "-", "1 - r0 omega / V"), ("pressure", "Pa", "brake-cylinder pressure"),
    ("rel_roll", "rad", "wheelset roll relative to the track"),
)
N_AXLE_OUT = len(AXLE_OUT_FIELDS)
VEH_OUT_FIELDS = (
    ("s", "m", "arc length of the vehicle reference"), ("v", "m/s", "speed"),
    ("accel", "m/s2", "longitudinal acceleration"),
    ("cb_ay", "m/s2", "carbody lateral acceleration (track frame, without gravity)"),
    ("cb_az", "m/s2", "carbody vertical acceleration"),
    ("status", "-", "bit flags: 1 NaN/Inf, 2 derailment limit, 4 contact loss, 8 kernel flag"),
)
N_VEH_OUT = len(VEH_OUT_FIELDS)

# offsets of the blocks of the Data buffer (computed by simrt.vehicle.layout, held in the Model)
ADR_FIELDS = (
    ("time", "-", "simulation time (s), one value"), ("step", "-", "step counter"),
    ("state", "-", "state vector"), ("n_state", "-", "its length"),
    ("in_axle", "-", "axle inputs"), ("in_global", "-", "global inputs"),
    ("out_wheel", "-", "wheel outputs"), ("out_axle", "-", "axle outputs"),
    ("out_veh", "-", "vehicle outputs"),
    ("patches", "-", "per wheel MAX_PATCHES x N_PATCH"), ("forces", "-", "per wheel forces"),
    ("npatch", "-", "per wheel patch count"), ("deriv", "-", "derivative scratch"),
    ("stage", "-", "integrator stages (7 x n_state)"), ("xtmp", "-", "stage state"),
    ("work", "-", "search scratch per wheel"), ("work_len", "-", "its length per wheel"),
    ("kin", "-", "per body kinematics scratch (KIN_FIELDS)"),
    ("accel", "-", "per body accelerations of the last evaluation (6 each)"),
    ("wear", "-", "per wheel wear accumulators (WEAR_FIELDS, wheel nodes, rail nodes)"),
    ("wear_len", "-", "their length per wheel (0: wear off)"),
    ("n_data", "-", "length of the buffer"),
)
N_ADR = len(ADR_FIELDS)

# Per wheel wear accumulators (simrt.core.wear), ahead of the wheel-node depths (the wheel
# profile's grid: circumference-averaged removed depth along the normal, m) and the
# rail-node values (removed depth times distance run, m2: over the run's distance, the mean
# depth per passage of this wheel)
WEAR_FIELDS = (
    ("dist", "m", "rolled distance (sum of V dt)"),
    ("work", "J", "frictional work of the wheel's patches (sum of power dt)"),
    ("wheel_area", "m2", "sum of depth x width deposited on the wheel nodes"),
    ("rail_area", "m3", "sum of value x width deposited on the rail nodes"),
    ("lost", "m2", "depth x width beyond the wheel grid (not deposited)"),
    ("steps", "-", "steps accumulated"),
)
N_WEAR = len(WEAR_FIELDS)

# status bits of a step (VO_STATUS, the loop's RT_STATUS): STATUS_NAME = 1 << index
STATUS_BITS = (
    ("nan", "-", "NaN or Inf in the state"),
    ("derail", "-", "a wheelset beyond the derailment limit (roll or lateral)"),
    ("loss", "-", "a wheel out of contact"),
    ("kernel", "-", "a contact kernel flagged its inputs (clamped, NaN or a bad parameter)"),
    ("coarse", "-", "a non-Hertzian wheel needed more than MAX_STRIPS strips: coarsened"),
)

# per-body kinematics of one evaluation: track frame origin and rotation (fixed frame), body
# rotation relative to it, the frame's angular velocity (track axes); in the fixed frame the
# body's absolute rotation rt rb, centre, centre velocity and angular velocity (wheelsets:
# without the spin), and the suspension's force and moment about the centre; the track row
KIN_FIELDS = tuple((f"o{i}", "m", "") for i in range(3)) + tuple(
    (f"rt{i}", "-", "") for i in range(9)) + tuple((f"rb{i}", "-", "") for i in range(9)) + tuple(
    (f"w{i}", "rad/s", "") for i in range(3)) + tuple(
    (f"ra{i}", "-", "") for i in range(9)) + tuple((f"c{i}", "m", "") for i in range(3)) + tuple(
    (f"vc{i}", "m/s", "") for i in range(3)) + tuple(
    (f"om{i}", "rad/s", "") for i in range(3)) + tuple(
    (f"sf{i}", "N", "") for i in range(3)) + tuple((f"sm{i}", "N m", "") for i in range(3)) + tuple(
    (f"tr_{n}", u, d) for n, u, d in TRACK_FIELDS)
N_KIN = len(KIN_FIELDS)


# per-wheel scratch ahead of the search's work array (sized table: name, size, unit, doc):
# the pose and velocities of the current stage, its loads and status for ``finish``, the pose
# of the last search, the patches and forces of a later stage, and (contact_stages "moved")
# the last search's patches, their count, 1 + the pair they were found on, and the copy
# ``dynamics.keep`` takes of pose0, count, pair, searches and patches
N_STIFF_DOF = 7  # a wheelset's six velocities and its track mass's (simrt.core.stiff)
N_DAMP = 1 + (N_STIFF_DOF + 1) * 2 * MAX_PATCHES  # a wheel's creep damping terms
# a wheelset's bounded modes: flag, scales, vectors, matrix work; accelerations, rolling, change
N_MODES = 1 + N_STIFF_DOF * (4 + 2 * N_STIFF_DOF)
SCRATCH_FIELDS = (
    ("pose", N_POSE, "m, rad", "wheel pose relative to its displaced rail (POSE_FIELDS)"),
    ("v_o", 3, "m/s", "velocity of the wheel origin relative to the rail (side-local)"),
    ("w", 3, "rad/s", "angular velocity of the wheel relative to the rail (side-local)"),
    ("loads", 6, "N, N m", "force and moment on the wheelset centre (track axes); the "
                           "lateral track mass takes the lateral force's reaction"),
    ("status", 1, "-", "STATUS bits of the wheel's contact"),
    ("damp", N_DAMP, "-", "the wheel's creep damping on the N_STIFF_DOF velocities it acts "
                          "on (its wheelset's six, the track mass's): count, then rate "
                          "(N s/m) and direction per term (simrt.core.stiff)"),
    ("modes", N_MODES, "-", "left wheel only: its wheelset's bounded creep modes this step "
                       "(stiff.modes: flag, scales, vectors, work)"),
    ("pose0", N_POSE, "m, rad", "pose of the last search (or of the step's first stage)"),
    ("patch", MAX_PATCHES * N_PATCH, "-", "patches of a later stage (PATCH_FIELDS rows)"),
    ("force", MAX_PATCHES * N_FORCE, "-", "forces of a later stage (FORCE_FIELDS rows)"),
    ("base", MAX_PATCHES * N_PATCH, "-", "the last search's patches (\"moved\")"),
    ("base_n", 1, "-", "their count"),
    ("base_pair", 1, "-", "1 + the pair they were found on (0: none yet)"),
    ("searches", 1, "-", "searches so far (a counter for the bench)"),
    ("keep", N_POSE + 3 + MAX_PATCHES * N_PATCH, "-",
     "keep(): pose0, base_n, base_pair, searches, then the base patches in use"),
    ("strips", N_STRIP_WORK, "-", "non-Hertzian strips of the current stage (STRIP_FIELDS "
                                  "rows, MAX_STRIPS of them), then their scratch"),
)

CTL_LINE = 8  # int64 words per 64-byte cache line


def lines(groups):
    """Offsets of a line table: each group of entries starts on a new CTL_LINE-word line.

    groups: a tuple of groups, each a tuple of (name, unit, doc[, choices]) entries. Returns
    (offsets by name, total words)."""
    at, out = 0, {}
    for group in groups:
        for k, entry in enumerate(group):
            out[entry[0]] = at + k
        at += CTL_LINE * -(-len(group) // CTL_LINE)
    return out, at


# Control segment of the real-time runtime (int64 words). The dynamics process publishes a
# stage (its offsets, then the sequence number with release); each contact worker owns one
# 64-byte line with its done counter: the header (whole lines), then one line per worker.
CTL_FIELDS = (
    ("seq", "-", "sequence number of the published stage (release store by the dynamics)"),
    ("xo", "-", "Data offset of the stage's state"),
    ("dxo", "-", "Data offset of the stage's derivative"),
    ("stage", "-", "integrator stage index (0: the step's first)"),
    ("cmd", "-", "what the workers do", ("serve", "quit")),
    ("n_workers", "-", "worker lines that follow the header"),
    ("stop", "-", "stop request to the loop (supervisor -> loop; written once)"),
    ("wake_ns", "ns", "deadline of the next step (0: afap); idle workers may sleep to it"),
    ("busy", "-", "bit mask of the workers the published stage is for (others skip it)"),
)
CTL_HEAD = lines((CTL_FIELDS,))[1]  # words before worker 0's line
WORKER_FIELDS = (
    ("done", "-", "sequence number of the last stage this worker finished (release store)"),
    ("state", "-", "the worker's state", ("starting", "ready", "gone")),
    ("pid", "-", "process id"),
    ("beats", "-", "stages served"),
)

# A lock-free SPSC ring's control words (simrt.runtime.ring): read-only after create; the
# producer's; the consumer's (three lines: the two sides never share a cache line)
RING_LINES = (
    (("capacity", "-", "records the body holds"), ("width", "-", "float64 per record"),
     ("policy", "-", "what a push onto a full ring does: count and go on, or count and set "
                     "the fault word", ("drop", "fault"))),
    (("head", "-", "records pushed (release store by the producer)"),
     ("dropped", "-", "pushes onto a full ring"), ("fault", "-", "1 once a fault-policy push "
                                                                  "failed")),
    (("tail", "-", "records popped (release store by the consumer)"),),
)

# The seqlock words of the loop's I/O snapshots (simrt.runtime.io), one line each
IOLOCK_LINES = ((("in", "-", "inputs snapshot (bridge -> loop)"),),
                (("out", "-", "outputs snapshot (loop -> bridges)"),),
                (("rig", "-", "rig block (supervisor -> bridges)"),))

# The lifecycle of a run: the loop, the supervisor and the CAN bridge's SIM_Status share it
LIFECYCLE = ("configured", "armed", "running", "stopped", "faulted")
# Why the loop's last call ended (RT_REASON)
END_REASONS = ("done", "stop", "nan", "overrun", "lost", "input_lost", "derail")

# The supervisor's words shared with the loop process (one line; int64)
SUP_FIELDS = (
    ("state", "-", "lifecycle state of the loop process", LIFECYCLE),
    ("beat", "-", "steps done at the last chunk (status; the heartbeat is Data's step)"),
    ("start", "-", "1: start the armed loop (supervisor -> loop)"),
    ("stop", "-", "1: close, or stop the running loop (supervisor -> loop)"),
    ("reason", "-", "why the run ended (RT_REASON)", END_REASONS),
)

# Clock and counters of the real-time loop (int64 words, ns where timed), kept between the
# loop's calls so deadlines run on across them.
RT_FIELDS = (
    ("next_ns", "ns", "absolute deadline (CLOCK_MONOTONIC) of the next step"),
    ("period_ns", "ns", "step period; 0 runs as fast as possible (afap)"),
    ("spin_ns", "ns", "busy-wait this long before each deadline instead of sleeping"),
    ("timeout_ns", "ns", "a worker silent this long in a stage is lost"),
    ("spin", "-", "1: spin while waiting for workers, 0: yield"),
    ("overrun_limit", "-", "safe-stop after this many consecutive overruns; 0: continue"),
    ("loss_stop", "-", "1: safe-stop when a worker is lost, 0: compute its wheels inline"),
    ("derail_stop", "-", "1: safe-stop at the derailment limit (status flag), 0: go on"),
    ("steps", "-", "steps done"),
    ("overruns", "-", "steps that ended after the next step's deadline"),
    ("missed", "-", "periods skipped after overruns (the simulation's lag, in steps)"),
    ("consecutive", "-", "current run of consecutive overruns"),
    ("worst_consecutive", "-", "longest run of consecutive overruns"),
    ("late_max_ns", "ns", "largest lateness (wake-up after the deadline)"),
    ("compute_max_ns", "ns", "largest compute time of a step"),
    ("lost", "-", "mask of the workers lost so far"),
    ("status", "-", "OR of the steps' status flags"),
    ("reason", "-", "why the last call ended: done, a stop request, NaN, overruns, a worker "
                    "lost, the inputs ring full, the derailment limit", END_REASONS),
    ("tel_rows", "-", "telemetry rows written by the last call"),
    ("input_busy", "-", "steps that kept the previous inputs: no consistent copy in time"),
    ("n_nan", "-", "steps flagged NaN/Inf"),
    ("n_derail", "-", "steps flagged beyond the derailment limit"),
    ("n_loss", "-", "steps with a wheel out of contact"),
    ("n_kernel", "-", "steps with a contact-kernel flag"),
    ("n_coarse", "-", "steps with a wheel whose strips were coarsened (STATUS coarse)"),
)
RT_BINS = 20000  # histogram bins of 1 us (the last one collects everything beyond)


class ModelArrays(NamedTuple):
    """The model the kernels read (``M``; built by simrt.vehicle.model.build): frozen arrays,
    float64 unless noted, rows of the named field tables."""

    scal: np.ndarray  # (N_SCALAR,) SCALAR_FIELDS
    bodies: np.ndarray  # (n_bodies, N_BODY) BODY_FIELDS
    wheelsets: np.ndarray  # (n_wheelsets, N_WHEELSET) WHEELSET_FIELDS
    pairs: np.ndarray  # (n_pairs, N_PAIR) PAIR_FIELDS; pair = section x n_kinds + kind
    wheel: np.ndarray  # (n_pairs, 3, nw) wheel profiles: h, dh/dy, d2h/dy2 (m)
    rail: np.ndarray  # (n_pairs, 3, nr) rail profiles: z, dz/dy, d2z/dy2 (m)
    susp: np.ndarray  # (n_elements, N_SUSP) SUSP_FIELDS
    track: np.ndarray  # (n_samples, N_TRACK) TRACK_FIELDS every t_ds from t_s0
    law: np.ndarray  # (N_LAW,) LAW_FIELDS
    friction: np.ndarray  # (2, n) friction table: slip speed (m/s), mu (n may be 0)
    table: np.ndarray  # (n_pairs, ny, nroll, nyaw, MAX_PATCHES, N_PATCH) contact tables
    table_count: np.ndarray  # (n_pairs, ny, nroll, nyaw) int64 slots per node
    table_cells: np.ndarray  # (n_pairs, ny - 1, nroll - 1, nyaw - 1) int64 cell kinds
    table_grid: np.ndarray  # (3, 3) lateral (m), roll, yaw (rad): first, step, count
    adr: np.ndarray  # (N_ADR,) int64 offsets of the Data blocks (ADR_FIELDS)


class Pair(NamedTuple):
    """A wheel and its rail profile on their uniform grids, side-local (what the contact
    search reads; simrt.core.geometry)."""

    w_y0: float  # m: wheel grid start (taping line at 0, toward the field side)
    w_dy: float  # m: wheel grid step
    wheel: np.ndarray  # (3, nw): radius offset h (m) above the taping line, dh/dy, d2h/dy2
    r0: float  # m: nominal rolling radius
    r_y0: float  # m: rail grid start
    r_dy: float  # m: rail grid step
    rail: np.ndarray  # (3, nr): height z (m, up), dz/dy, d2z/dy2


def _const(text: str) -> str:
    return text.upper().replace("-", "_").replace(" ", "_")


def _codes(prefix, entry):
    """T_NAME_CHOICE for each choice of a coded field (none for a plain one)."""
    for k, c in enumerate(entry[3] if len(entry) > 3 else ()):
        globals()[f"{prefix}_{_const(entry[0])}_{_const(c)}"] = k


def _generate(prefix, table):
    """T_NAME for each field, and its codes."""
    for i, entry in enumerate(table):
        globals()[f"{prefix}_{_const(entry[0])}"] = i
        _codes(prefix, entry)


def _generate_sized(prefix, table):
    """T_NAME offsets of a sized table and its total N_T."""
    at = 0
    for name, size, _unit, _doc in table:
        globals()[f"{prefix}_{_const(name)}"] = at
        at += size
    globals()[f"N_{prefix}"] = at


def _generate_lines(prefix, groups):
    """T_NAME offsets of a line table (``lines``), its total N_T, and coded choices."""
    at, total = lines(groups)
    for name, off in at.items():
        globals()[f"{prefix}_{_const(name)}"] = off
    for group in groups:
        for entry in group:
            _codes(prefix, entry)
    globals()[f"N_{prefix}"] = total


def names(table) -> tuple[str, ...]:
    """The field names of a record table, in order."""
    return tuple(entry[0] for entry in table)


def choices(table, name: str) -> tuple[str, ...]:
    """The choice names of a coded field (argparse ``choices``, pydantic ``Literal``)."""
    for entry in table:
        if entry[0] == name:
            if len(entry) < 4:
                raise KeyError(f"field {name!r} is not coded")
            return tuple(entry[3])
    raise KeyError(f"no field {name!r}")


def code(table, name: str, value: str) -> int:
    """The code of one choice of a coded field; a ValueError names the field and its
    choices."""
    known = choices(table, name)
    if value not in known:
        raise ValueError(f"{name}: {value!r} is not one of {', '.join(map(repr, known))}")
    return known.index(value)


def stub() -> str:
    """The text of fields.pyi: every public name of this module with its type."""
    out = ['"""Generated by simrt.core.fields.stub(): names for editors and type checkers."""',
           "", "from typing import NamedTuple", "", "import numpy as np", ""]
    for name, v in list(globals().items()):
        if name.startswith("_") or name in ("NamedTuple", "np"):
            continue
        if isinstance(v, type) and issubclass(v, tuple) and hasattr(v, "_fields"):
            out += ["", f"class {name}(NamedTuple):"]
            out += [f"    {f}: {_type_name(t)}" for f, t in v.__annotations__.items()]
            out.append("")
        elif hasattr(v, "__code__"):
            co = v.__code__
            args = ", ".join(co.co_varnames[:co.co_argcount])
            ret = v.__annotations__.get("return")
            out.append(f"def {name}({args}){f' -> {_type_name(ret)}' if ret else ''}: ...")
        elif isinstance(v, bool | int | float | str | tuple):
            out.append(f"{name}: {type(v).__name__}")
    return "\n".join(out).replace("\n\n\n\n", "\n\n\n") + "\n"


def _type_name(t) -> str:
    if isinstance(t, str):
        return t
    return "np.ndarray" if t is np.ndarray else t.__name__


_generate("P", PATCH_FIELDS)
_generate("Q", POSE_FIELDS)
_generate("L", LAW_FIELDS)
_generate("C", FORCE_FIELDS)
_generate("SR", STRIP_FIELDS)
_generate("B", BODY_FIELDS)
_generate("D", DOF_FIELDS)
_generate("W", WHEELSET_FIELDS)
_generate("PR", PAIR_FIELDS)
_generate("S", SUSP_FIELDS)
_generate("T", TRACK_FIELDS)
_generate("M", SCALAR_FIELDS)
_generate("AI", AXLE_IN_FIELDS)
_generate("GI", GLOBAL_IN_FIELDS)
_generate("WO", WHEEL_OUT_FIELDS)
_generate("AO", AXLE_OUT_FIELDS)
_generate("VO", VEH_OUT_FIELDS)
_generate("A", ADR_FIELDS)
_generate("K", KIN_FIELDS)
_generate("X", CTL_FIELDS)
_generate("WK", WORKER_FIELDS)
_generate("RT", RT_FIELDS)
_generate("WR", WEAR_FIELDS)
_generate_lines("SUP", (SUP_FIELDS,))
_generate_lines("RG", RING_LINES)
_generate_lines("IO", IOLOCK_LINES)
_generate_sized("SCR", SCRATCH_FIELDS)
for _k, (_name, _u, _d) in enumerate(STATUS_BITS):
    globals()[f"STATUS_{_const(_name)}"] = 1 << _k
