"""Column layout of the matrices the compiled muscle step works on, for every family.

One state matrix (n, N_STATE), one parameter table (n, N_PARAM) and one output
matrix (n, N_OUT) hold muscles of any force model family side by side: the
columns every family uses (pulse schedule, stimulation limits, published
signals) are at the same place for all, each family's own columns follow.

Published signals (fes_sim.wire.fields.MUSCLE_SIGNALS) sit at shared columns,
and every family writes its counterpart of each there (0 where it has none),
so copying them out needs no knowledge of the family.
"""

import enum


class Family(enum.IntEnum):
    """Force model family of a muscle (the ``P_FAMILY`` column)."""

    DEMAR = 0      # Eckert et al. 2009 (seed), El Makssoud; variants original / new
    DING2003 = 1   # Ding, Wexler, Binder-Macleod 2003: frequency
    DING2007 = 2   # Ding et al. 2007: pulse width
    HMED2018 = 3   # Hmed et al. 2018 (after Ding 2003): intensity


FAMILY_NAMES = tuple(f.name.lower() for f in Family)

# --- State matrix (n, N_STATE) ---------------------------------------------------
# Published signals: DEMAR's k_c (N/m), F_c (N), eps_c (1); Ding's F (N) is at F_C.
K_C, F_C, EPS_C = 0, 1, 2
# Pulse schedule, every family: latest and previous pulse times (s, -inf: none),
# next pulse (s, inf: none), recruitment-like factor of the latest pulse (1; the
# ``alpha`` signal), and the held setting (pw s, intensity A, frequency Hz).
T_LAST, T_PREV, T_NEXT, ALPHA, PW, AMP, FREQ = 3, 4, 5, 6, 7, 8, 9
FAMILY_STATE = 10
# DEMAR: fitness phi (1): the fraction of F_m and k_m left (fatigue); the share of k_c
# (N/m) and F_c (N) of the motor units recruited by will (voluntary drive).
PHI, K_V, F_V = FAMILY_STATE, FAMILY_STATE + 1, FAMILY_STATE + 2
# Ding families: CN (1), the pulse sum S (1), A (N/s), Km (1), tau1 (s), and the
# pulse-width factor g (1) of the latest pulse that scales A (Ding 2007; 1 otherwise).
CN, S_SUM, A, KM, TAU1, G = range(FAMILY_STATE, FAMILY_STATE + 6)
# Every family: the voluntary activation a (1, 0..1) held over the step (the
# ``activation`` signal; fes_sim.muscle.emg), an input like the held setting.
VOL = FAMILY_STATE + 6
N_STATE = FAMILY_STATE + 7

# --- Output matrix (n, N_OUT), values at the end of a step --------------------------
# command u (1/s; 0 for the Ding families), strain eps (1), length (m), total
# force (N), fatigue: the fraction of the rested maximal force left (1 = rested).
OUT_U, OUT_EPS, OUT_LENGTH, OUT_FORCE, OUT_FATIGUE = range(5)
N_OUT = 5

# --- Parameter table (n, N_PARAM) ----------------------------------------------------
# Shared: family code, fatigue on (1) / off (0), stimulation limits (s, A, Hz),
# largest RK4 sub-step (s), muscle rest length L0 (m).
P_FAMILY, P_FATIGUE, P_PW_MAX, P_I_MAX, P_F_MAX, P_H_MAX, P_L0 = range(7)
SHARED_PARAM_COLUMNS = ('family', 'fatigue', 'pw_max_s', 'i_max_a', 'f_max_hz', 'h_max_s',
                        'l0')
P_BASE = len(SHARED_PARAM_COLUMNS)
# DEMAR columns (fes_sim.muscle.params.DEMAR_COLUMNS order), then two derived ones.
(P_VARIANT, P_K_M, P_F_M, P_K_S, P_K_P, P_K_EP, P_L_C0, P_FL_WIDTH, P_U_P, P_U_M, P_T_C,
 P_T_TR, P_T_RISE, P_A_PW, P_A_I, P_B, P_C, P_TAU_FAT_PHI, P_ALPHA_PHI, P_T_ZERO_RISE,
 P_T_ZERO_FALL) = range(P_BASE, P_BASE + 21)
# Ding columns (fes_sim.muscle.models.ding2003.DING_COLUMNS order). P_A_REST holds
# A's rested value: a_rest (Ding 2003, Hmed 2018) or a_scale (Ding 2007).
(P_TAU_C, P_R0_KM, P_A_REST, P_KM_REST, P_TAU1_REST, P_TAU2, P_TAU_FAT, P_ALPHA_A,
 P_ALPHA_KM, P_ALPHA_TAU1, P_PD0, P_PDT, P_A_R, P_B_S, P_I_S,
 P_C_R) = range(P_BASE, P_BASE + 16)
N_PARAM = P_BASE + 21
