"""The reference paper's figures that our runs are compared with, written once (docs/testbench.md
describes them in prose). Thresholds in [N] / [Nm], durations in [ms]; None = not detected ("-" in
the paper's tables). Used by the analysis (the thresholds' safety factor), the report (figure
numbers), the suite's report.md and `reflex scenario compare`."""
from __future__ import annotations

# Sec. V-C: thresholds = safety factor x the largest |estimate| of a contact-free run
SAFETY_FACTOR = 2.0

# Table II (real bench): thresholds per method, (force max of x and y [N], moment [Nm])
PAPER_THR = {"mo_k20": (13, 0.8), "mo_k100": (22, 2), "mo_k135": (29, 2.6), "mo_k200": (43, 3.8),
             "mo_k500": (108, 9.2), "direct_ekf": (29, 2.2)}
# Table II (real bench): detection duration per scenario and method [ms]
PAPER_T2 = {
    "platform_collision": {"mo_k20": 12, "mo_k100": 6, "mo_k135": 6, "mo_k200": 6, "mo_k500": 6, "direct_ekf": 3},
    "link1_collision": {"mo_k20": 14, "mo_k100": 10, "mo_k135": 10, "mo_k200": 11, "mo_k500": None, "direct_ekf": 6},
    "link2_collision": {"mo_k20": 34, "mo_k100": 24, "mo_k135": 25, "mo_k200": None, "mo_k500": None,
                        "direct_ekf": 17},
    "chain_clamping": {"mo_k20": 41, "mo_k100": 41, "mo_k135": 47, "mo_k200": None, "mo_k500": None,
                       "direct_ekf": 39},
}
PAPER_SIM = {"platform_collision": 1}   # Sec. IV-C: platform collision detected after 1 ms (simulation)
# Table III: reduction of the detection duration, direct method against MO k=135 [%]
PAPER_T3 = {"platform_collision": 50, "link1_collision": 40, "link2_collision": 32, "chain_clamping": 17}
# the paper's row names of Tables II and III
ROW_NAME = {"platform_collision": "Platform collision", "link1_collision": "First-link collision",
            "link2_collision": "Second-link collision", "chain_clamping": "Chain clamping"}

# Sec. IV-C (simulation): accuracy of the platform acceleration, translational axes
EKF_NRMSE_MAX = 0.012        # EKF: NRMSE below this
EKF_SNR_MIN_DB = 25.0        # EKF: SNR at least this [dB]
NUMERIC_NRMSE = 0.09         # numerical differentiation baseline
NUMERIC_SNR_DB = 8.0         # [dB]

# ISO/TS 15066 as cited by the paper [N]
ISO_MIN, ISO_MAX = 110.0, 420.0          # transient/quasi-static range over the body regions
ISO_UPPER_LIMB = (110.0, 210.0)          # upper limbs, quasi-static

# the paper's figures our report's PNGs correspond to (simulation / bench)
FIGURES = {"accel": "Fig. 4/8", "forces": "Fig. 5/10", "imu_calib": "Fig. 7"}
