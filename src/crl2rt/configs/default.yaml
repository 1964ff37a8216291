# crl2rt default configuration. Every value the code uses lives here; the schema, valid ranges
# and the source of each default are in src/crl2rt/config.py. Sources:
#   [paper] CRL2RT paper  [flappy] Purdue Flappy simulator  [lit] published result
#   [calibrated] fitted to the paper's Table 11  [assumed] our choice  [derived] from a benchmark
seed: 0

plant:
  inertia:                 # per-wing mass matrix, Eq. 11                         [flappy]
    J_WYY: 4.67e-9         # wing about its span axis, at the pivot   kg m^2
    J_WZZ: 5.95e-8         # wing about the stroke axis               kg m^2
    J_WYZ: 1.31e-8         # product of inertia                       kg m^2
    J_MZZ: 1.70e-7         # arm + reflected rotor                    kg m^2
  motor:
    const_motor: 0.1       # N m at |action| = 1, Eq. 2                           [calibrated]
  aero:                    # quasi-steady blade element, fixed bench              [flappy]
    rho: 1.18              # air density kg/m^3                                   [lit]
    wing_length: 0.07      # R, m
    mean_chord: 0.021212   # c-bar, m
    r22: 0.28420           # non-dimensional 2nd area moment
    r33: 0.20583           # non-dimensional 3rd area moment
    z_cp2: 0.24635         # non-dimensional moment for the pitch (feathering) torque
    z_rd: 1.17455          # non-dimensional moment for rotational damping
    cn_coeffs: [1.8, 1.95, 1.5]              # C_N = a sin2α cosα + b sinα − c cos2α sinα
    dcp_coeffs: [0.46, 0.332, 0.037, 0.013]  # d_cp = d0 − d1 cosα − d3 cos3α − d5 cos5α
    rot_damping_coeff: 5.0                   # rotational damping coefficient
  tandem:                  # Eqs. 12-15: T = (1 + C_tandem) T_wing
    mean_fore: -0.14       # cycle-mean at 180° counter-stroking, forewings   [lit: Sun & Lan 2004]
    mean_hind: -0.16       # same, hindwings                                  [lit: Sun & Lan 2004]
    unsteady_gain: 0.1     # amplitude of the partner-dependent part          [assumed]
    phi_ref_deg: 60.0      # angle scale of the coupling term                 [assumed]
    kappa_max: 2.0         # soft saturation of the coupling term             [assumed]
  membrane:                # viscoelastic tensioned membrane T_VTM
    theta_lim: 0.785       # pitch stop, rad                                  [flappy]
    k_m: 1.0e-4            # membrane stiffness inside the stop, N m/rad      [assumed]
    c_m: 1.0e-9            # membrane damping, N m s/rad                      [assumed]
    k_s: 0.05              # stop stiffness, N m/rad                          [assumed]
    c_s: 1.0e-5            # stop damping, N m s/rad                          [assumed]
    smooth_width: 0.01     # width of the C1 step that engages the stop, rad  [assumed]
  yaw:                     # yaw mechanism T_YAW, Load 2 only                  [assumed]
    bias_rad: 0.12         # bias-spring neutral, +left / -right, rad
    k_bias: 5.0e-3         # bias-spring stiffness, N m/rad
    contact_rad: 0.5       # shifted stop on the side opposite the bias, rad
    k_contact: 0.05        # contact stiffness, N m/rad
    c_contact: 1.0e-5      # contact damping, N m s/rad

condition:                 # overlaid by configs/conditions/<name>.yaml        [paper, Table 5]
  name: load1-60hz
  frequency_hz: 60.0
  yaw_mechanism: false

reference:                 # CPG, Eq. 1, and the amplitude sampling rule       [paper]
  phases_deg: [0.0, 0.0, 180.0, 180.0]   # hindwings counter-stroke the forewings [assumed]
  amplitude_nominal_deg: 60.0
  amplitude_min_deg: 45.0
  amplitude_max_deg: 75.0
  amplitude_step_deg: 2.5
  amplitude_sd_deg: 10.0
  p_nominal: 0.5           # probability of the nominal amplitude at each draw
  amplitude_hold_s: 0.5    # a new draw every hold, applied at the next upward zero crossing [assumed]

task:
  history: 7               # M in Eq. 76                                       [paper]
  horizon: 3               # H in Eq. 76                                       [paper]
  cost_scale: 0.15915494309189535   # λ = 1/(2π): 90° error on all four wings costs 1 [assumed]
  damage_deg: 90.0         # |E| beyond this hits the support                  [paper]
  angle_scale_rad: 1.5707963267948966   # angles divided by this before the network [assumed]

sim:
  dt: 0.0005               # zero-order-hold step, s                           [paper]
  integrator: fast         # fast (fixed-step Radau IIA, numba) | radau (SciPy reference)
  substeps: 16             # fast integrator substeps per dt                   [derived: bench plant]
  newton_tol: 1.0e-7       # scaled Newton increment norm for convergence
  newton_max_iter: 10
  radau_rtol: 1.0e-8       # SciPy reference tolerances
  radau_atol: 1.0e-10

controllers:
  pid:                     # Table 2
    kp: 0.48
    ki: 2.0e-5
    kd: 7.0e-4
    integral_limit: 50.0   # rad s                                             [assumed]
  apid:                    # Table 3, MIT rule
    kp: 0.576
    ki: 2.4e-5
    kd: 8.4e-4
    integral_limit: 50.0
    learning_rate: 5.0e-6
    gain_max_factor: 10.0  # each gain stays in [0, factor x initial]          [assumed]
  mrac:                    # Table 4 feedback gains; AR plant model by RLS      [assumed]
    kp: 0.576
    ki: 2.4e-5
    kd: 8.4e-4
    integral_limit: 50.0
    ar_order: 2
    forgetting: 0.999
    rls_init_cov: 1000.0
    model_pole: 0.0        # reference model y_m[k+1] = p y_m[k] + (1 - p) r[k+1]
    feedforward_gain: 0.5
    b_min: 1.0e-4
  mrac_paper:              # controller mrac-paper: the MRAC above with a weaker feedforward, a
                           # paper-level baseline (docs/learning.md); every other value as mrac's
    kp: 0.576
    ki: 2.4e-5
    kd: 8.4e-4
    integral_limit: 50.0
    ar_order: 2
    forgetting: 0.999
    rls_init_cov: 1000.0
    model_pole: 0.0
    feedforward_gain: 0.005  # MRAC alone within x1.5 of Table 11's MRAC column, all six    [calibrated]
    b_min: 1.0e-4

network:                   # actor on edge and cloud, critic on the cloud only
  actor_hidden: [64, 64]   # Fig. 7's compact actor; 80-64-64-4                 [assumed]
  actor_activation: tanh
  actor_output: tanh       # actions in [-1, 1]
  critic_hidden: [128, 128, 64, 64, 32, 32]   # seven linear layers (Fig. 8), sized for a CPU [assumed]
  critic_activation: tanh   # relu critics died under Lion's sign updates here (docs/learning.md) [calibrated]

edge:                      # time-interleaving, Alg. 1
  controller: pid          # the classical controller in the interleave: pid | apid | mrac | mrac-paper
  classical_steps: 1       # classical steps per cycle (even k with the paper's 1:1)  [paper]
  actor_steps: 1           # actor steps per cycle (odd k); 0 = classical only        [paper]
  ticp: 0.3                # ε_TICP, Eq. 55: perturbation drawn uniformly in [-ε, ε]      [calibrated]
  ticp_mode: relative      # relative: a (1 + u), the controller's capability scaled | additive: a + u [calibrated]
  actor_mode: residual     # residual: added to the controller's action | direct: the action (Eq. 39) | gain [calibrated]
  shield_deg: 45.0         # actor's turn given to the classical controller while |E| > this; 0 = off [assumed]
  gc_freeze: true          # gc.freeze() after start-up, collector off in the loop
  # performance guard (edge/guard.py, docs/reliability.md): trip when the relative tracking
  # error sum c / sum l over a window under the actor exceeds the classical one's (1 + margin)
  # + margin_abs. PID 60 Hz: classical 0.34-0.38 per window, learning <= 0.42, saturating 0.52-0.75
  guard_window_steps: 200  # 0.1 s: 6 flap cycles at 60 Hz, 2 at 20 Hz; 0 = off               [calibrated]
  guard_settle_steps: 50   # steps after a switch actor <-> classical left out of both windows [calibrated]
  guard_margin: 0.25       # relative margin over the classical ratio                         [calibrated]
  guard_margin_abs: 0.02   # absolute margin (MRAC's own windows vary 0.003-0.022 at 20 Hz)   [calibrated]
  guard_hold_steps: 1000   # 0.5 s classical after a trip, 4x per trip in a row, at most 4^15x  [assumed]
  # its no-regression tier (docs/learning.md, "The no-regression guarantee"): a trip when the
  # cost of the last window under the actor exceeds the classical controller's at the same
  # amplitudes by the margin, widened as sqrt(window / n) while only n steps are in; audits
  # re-measure the classical costs
  guard_regress_window_steps: 2000  # 1 s: two amplitude holds                          [assumed]
  guard_regress_margin: 0.05        # PID alone's 2000-step ratio varies 1.8-6.6 % (cv) [assumed]
  guard_allow_steps: 4000           # 2 s: first actor steps at a 50 % margin; 0 = off  [assumed]
  guard_audit_every_steps: 8000     # 4 s of actor steps in a row, then                 [assumed]
  guard_audit_steps: 1000           # 0.5 s of the classical controller alone           [assumed]

learner:                   # Section VI-B
  gamma: 0.9               # discount                                         [paper]
  actor_lr: 3.0e-6         # Lion; the paper's 0.015 damages the plant here (docs/learning.md) [calibrated]
  critic_lr: 3.0e-4        # Lion; the paper's 0.0015 likewise                [calibrated]
  lion_betas: [0.9, 0.99]  # lion-pytorch defaults                            [lit]
  weight_decay: 0.0
  replay_size: 2000        #                                                  [paper]
  critic_batch: 512        #                                                  [paper]
  actor_batch: 16          #                                                  [paper]
  start_step: 10           # training starts once this many transitions exist [paper]
  init_gain: 1.0           # Xavier-uniform gain, zero biases                 [paper]
  output_init_scale: 0.01  # extra factor on the actor's last layer at init: starts near zero [calibrated]
  device: auto             # auto | cpu | cuda
  torch_threads: 1         # the trainer yields the CPU to the control loop

composer:                  # Alg. 2
  enabled: true
  segment_steps: 1000      # L: one amplitude hold, 10-30 flapping cycles      [assumed]
  max_segments: 5          # N: segments per dynamic descent phase            [assumed]
  beta: 0.5                # partial-update factor                            [assumed]
  noise_partial: 0.064     # noise scales of the four branches                [paper]
  noise_slow: 0.04         #                                                  [paper]
  noise_explore: 0.2       #                                                  [paper]
  noise_scale: 0.25        # factor on the three: the paper's went with an actor_lr 5000x ours,
                           # at ours they outran the gradient (docs/learning.md) [calibrated]
  abort_margin: 0.25       # a segment whose running Q-bar exceeds the best by this fraction
                           # ends early, back to the best weights; 0 = the paper's rule [calibrated]
  abort_check_fraction: 0.125 # checked every this fraction of L, from the first on     [assumed]
  abort_margin_fraction: 0.25  # the margin is for a mean over this fraction of L; over n steps
                           # margin * sqrt(this * L / n), as the noise of a mean; 0 = flat [calibrated]
  best_weights: mean       # kept as the best by an improving segment: mean (of the weights the edge
                           # ran, what its Q-bar measured) | end (all its updates, the paper)  [calibrated]
  level_rule: linear       # segments judged on cost / level^p, level = lambda sum |r_k| over the
                           # segment: p = 1 (linear) or fitted online (fit; docs/learning.md) [calibrated]
  level_fit_blocks: 8      # the fit compares blocks of one amplitude hold within groups of this many [assumed]

runner:                    # the cloud core's cadence, in every driver (roles/cloud.py)
  updates_per_step: 1.0    # learner updates per control step (update-to-data ratio)
  publish_every: 50        # learner updates between weight publications to the edge
