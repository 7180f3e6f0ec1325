"""Type stub of the native module adacorl._core (crates/py). Arrays are numpy float64/int64."""

import numpy as np
from numpy.typing import NDArray

__version__: str

# --- amm (crates/py/src/amm.rs) ---------------------------------------------------------
# Traces: s, a, x, c (T,) int64 (x, c may be None; -1 = unknown), offsets (I + 1,) int64.
# Log-parameters: log_b_x (K,), log_T_x (K|1, S|1, A|1, K), log_pi (K, S, A), float64.

def amm_check_params(
    log_b_x: NDArray[np.float64], log_T_x: NDArray[np.float64], log_pi: NDArray[np.float64],
) -> None:
    """Check the log-parameters alone (shapes agree, entries finite or -inf)."""

def amm_forward_backward(
    s: NDArray[np.int64], a: NDArray[np.int64], offsets: NDArray[np.int64],
    x: NDArray[np.int64] | None, c: NDArray[np.int64] | None, p_c: float | None,
    log_b_x: NDArray[np.float64], log_T_x: NDArray[np.float64], log_pi: NDArray[np.float64],
    return_gamma: bool = True,
) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64],
           NDArray[np.float64], NDArray[np.float64]]:
    """(log_normalizer (I,), gamma (T, K) | None, u_b_x (K,), u_T_x (log_T_x.shape), u_pi (K, S, A))."""

def amm_cvi_solve_rows(
    e: NDArray[np.float64], A_eq: NDArray[np.float64], A_in: NDArray[np.float64],
    lam0: NDArray[np.float64], max_iter: int, rtol: float,
) -> tuple[NDArray[np.float64], NDArray[np.bool_], int]:
    """CVI rows (Eq. 4.34): e, lam0 (B, n); A_eq (B, m_eq, n), A_in (B, m_in, n).
    (lambda (B, n), converged (B,), iterations)."""

def amm_cvi_kkt_rows(
    lam: NDArray[np.float64], e: NDArray[np.float64], A_eq: NDArray[np.float64],
    A_in: NDArray[np.float64], active_tol: float,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """KKT check of CVI rows: (stationarity (B,), min_mu (B,))."""

def amm_viterbi(
    s: NDArray[np.int64], a: NDArray[np.int64], offsets: NDArray[np.int64],
    x: NDArray[np.int64] | None, c: NDArray[np.int64] | None, p_c: float | None,
    log_b_x: NDArray[np.float64], log_T_x: NDArray[np.float64], log_pi: NDArray[np.float64],
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """(path (T,), log_prob (I,)); -1 / -inf on a trace with no possible path."""

def amm_ffbs(
    s: NDArray[np.int64], a: NDArray[np.int64], offsets: NDArray[np.int64],
    x: NDArray[np.int64] | None, c: NDArray[np.int64] | None, p_c: float | None,
    log_b_x: NDArray[np.float64], log_T_x: NDArray[np.float64], log_pi: NDArray[np.float64],
    seed: int,
) -> NDArray[np.int64]:
    """One posterior sample of the latent paths, (T,); -1 on a trace with no possible path."""

def amm_sample(
    b_x: NDArray[np.float64], T_x: NDArray[np.float64], T_s: NDArray[np.float64],
    pi: NDArray[np.float64], b_s: NDArray[np.float64], n_traces: int, length: int, seed: int,
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64]]:
    """Flat (s, a, x), each (n_traces * length,); trace i is steps i*length .. (i+1)*length."""

# --- planning (crates/py/src/planning/) ---------------------------------------------------
# Every int argument (state, action, obs, count, seed) must be a Python int or a numpy
# integer scalar (never a bool or a float) within the model's range; every number an int or
# float. Bad values raise InvalidDataError / InvalidConfigError / InvalidModelError naming
# the argument (crates/py/src/args.rs), never OverflowError, TypeError or a Rust panic.
# Caps: particles and K <= 2**24, D <= 2**16, K * (D + 1) <= 2**26, time budget <= 1e6 s.

class Pomdp:
    """A POMDP held by Rust (Tiger, RockSample, Tag or tabular)."""

    @property
    def num_actions(self) -> int: ...
    @property
    def discount(self) -> float: ...
    @property
    def name(self) -> str: ...
    @property
    def num_states(self) -> int | None: ...
    @property
    def num_hidden(self) -> int | None: ...
    @property
    def num_observations(self) -> int | None: ...
    def step(self, state: int, action: int, u: float) -> tuple[int, int, float, bool]: ...
    def obs_prob(self, obs: int, next: int, action: int) -> float: ...
    def is_terminal(self, state: int) -> bool: ...
    def mdp_upper_bound(self, state: int) -> float | None: ...
    def initial_particles(self, n: int, seed: int) -> NDArray[np.uint64]: ...
    def transitions(self, state: int, action: int) -> tuple[NDArray[np.uint64],
                                                            NDArray[np.float64]]: ...
    def reward(self, state: int, action: int) -> float: ...

def tiger(accuracy: float = 0.85, discount: float = 0.95) -> Pomdp: ...
def rock_sample(n: int, k: int) -> Pomdp: ...
def tag() -> Pomdp: ...
def tabular_pomdp(t: NDArray[np.float64], o: NDArray[np.float64], r: NDArray[np.float64],
                  b0: NDArray[np.float64], discount: float,
                  terminal: NDArray[np.bool_] | None = None,
                  num_hidden: int | None = None) -> Pomdp: ...
def tabular_pomdp_sparse(
        dims: tuple[int, int, int],
        t_csr: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]],
        o_csr: tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]],
        r: NDArray[np.float64], b0: NDArray[np.float64], discount: float,
        terminal: NDArray[np.bool_] | None = None,
        num_hidden: int | None = None) -> Pomdp: ...
def value_iteration(model: Pomdp, tolerance: float, max_iterations: int,
                    policy: bool) -> dict: ...
def value_iteration_table(model: Pomdp, tolerance: float, max_iterations: int) -> dict: ...

class MdpBounds:
    """The MDP solution of a model, shared (not copied) by every planner given it."""

    iterations: int
    residual: float
    error_bound: float
    one_sided: bool
    seconds: float
    model_name: str
    @property
    def num_states(self) -> int: ...
    @property
    def values(self) -> NDArray[np.float64]: ...
    @property
    def upper_bound(self) -> NDArray[np.float64]: ...
    @property
    def policy(self) -> NDArray[np.int64]: ...
    def at(self, state: int) -> tuple[float, float, int]: ...
    @property
    def observation_policy(self) -> TabulatedPolicy | None: ...

class TabulatedPolicy:
    """An observation-only policy and lower bounds on its value per state."""

    @property
    def values(self) -> NDArray[np.float64]: ...
    @property
    def policy(self) -> NDArray[np.int64]: ...

def mdp_bounds(model: Pomdp, tolerance: float, max_iterations: int,
               progress: object | None = None, lower: bool = False) -> MdpBounds: ...

class ParticleBelief:
    """Remembers its model's fingerprint: a planner of another model refuses it."""

    def __init__(self, model: Pomdp, num_particles: int | None = None,
                 particles: list[int] | NDArray[np.integer] | None = None,
                 seed: int | None = None) -> None: ...
    def update(self, action: int, obs: int) -> str: ...
    @property
    def particles(self) -> NDArray[np.uint64]: ...

class ExactBelief:
    def __init__(self, model: Pomdp, observed: int | None = None,
                 probs: list[float] | NDArray[np.float64] | None = None,
                 seed: int | None = None) -> None: ...
    def update(self, action: int, obs: int) -> str: ...
    @property
    def observed(self) -> int: ...
    @property
    def probs(self) -> NDArray[np.float64]: ...

class Despot:
    def __init__(self, model: Pomdp, k: int, depth: int, lambda_: float, epsilon_0: float,
                 xi: float, time_budget: float | None, max_trials: int | None,
                 upper_bound: str | float | NDArray[np.float64] | MdpBounds,
                 default_policy: str | int | NDArray[np.uint32] | MdpBounds | TabulatedPolicy,
                 seed: int,
                 time_margin: float | None = None, threads: int | None = None,
                 reuse_min: float | None = None) -> None: ...
    def plan(self, belief: ParticleBelief | ExactBelief) -> int: ...
    def plan_after(self, action: int, obs: int, belief: ParticleBelief | ExactBelief) -> int: ...
    def plan_during(self, belief: ParticleBelief | ExactBelief, action: int) -> None: ...
    def action_after(self, obs: int, belief: ParticleBelief | ExactBelief) -> int: ...
    def last_stats(self) -> dict | None: ...
    def root_action_values(self) -> list[tuple[int, float, float]] | None: ...
    def run_episode(self, max_steps: int, num_particles: int, exact: bool,
                    interleaved: bool, seed: int) -> dict: ...

# --- task (crates/py/src/task.rs) -------------------------------------------------------
# A factor: (next (C, S, A, M) uint32, prob (C, S, A, M) float64, event (C, S, A, M) uint32,
# num_events, state names, action names).

Factor = tuple[NDArray[np.uint32], NDArray[np.float64], NDArray[np.uint32], int, list[str],
               list[str]]

class FactoredTask:
    """A factored task held by Rust; joint state s_H + S_H * (s_R + S_R * s_E)."""

    @property
    def name(self) -> str: ...
    @property
    def sizes(self) -> tuple[int, int, int]: ...
    @property
    def num_states(self) -> int: ...
    @property
    def num_actions(self) -> tuple[int, int]: ...
    @property
    def discount(self) -> float: ...
    @property
    def horizon(self) -> int | None: ...
    @property
    def robot_wait(self) -> int | None: ...
    @property
    def reward_range(self) -> tuple[float, float]: ...
    def join(self, human_state: int, robot_state: int, env_state: int) -> int: ...
    def split(self, state: int) -> tuple[int, int, int]: ...
    def is_terminal(self, state: int) -> bool: ...
    def near(self, human_state: int, robot_state: int) -> bool: ...
    def successors(self, human_state: int, robot_state: int, env_state: int,
                   human_action: int, robot_action: int
                   ) -> tuple[NDArray[np.uint32], NDArray[np.uint32], NDArray[np.uint32],
                              NDArray[np.float64], NDArray[np.float64]]: ...
    def reward(self, human_state: int, robot_state: int, env_state: int, human_action: int,
               robot_action: int) -> float: ...
    def step(self, human_state: int, robot_state: int, env_state: int, human_action: int,
             robot_action: int, u: float) -> tuple[int, int, int, float, bool]: ...
    def reachable_progress(self) -> list[bool]: ...
    def progress_levels(self) -> list[list[int]]: ...

def factored_task(name: str, human: Factor, robot: Factor, environment: Factor,
                  robot_context: NDArray[np.uint32], terminal: NDArray[np.bool_],
                  reward_env: NDArray[np.float64], reward_proximity: NDArray[np.float64],
                  reward_human: NDArray[np.float64], reward_robot: NDArray[np.float64],
                  reward_progress: NDArray[np.float64], safety: NDArray[np.bool_],
                  initial_human: NDArray[np.float64], initial_robot: NDArray[np.float64],
                  initial_environment: NDArray[np.float64], discount: float,
                  horizon: int | None = None, robot_wait: int | None = None
                  ) -> FactoredTask: ...

# --- robot (crates/py/src/robot.rs) -----------------------------------------------------

class RobotPomdp(Pomdp):
    """The robot's POMDP of a task and an AMM (b_x (K,), T_x (K, S, A, K), pi (K, S, A),
    g (S_E | 1, S_H, A_R | 1) uint32 or None); states s * K + x."""

    def __new__(cls, task: FactoredTask, b_x: NDArray[np.float64], t_x: NDArray[np.float64],
                pi: NDArray[np.float64], g: NDArray[np.uint32] | None = None) -> RobotPomdp: ...
    @property
    def factored_task(self) -> FactoredTask: ...
    @property
    def num_latent(self) -> int: ...
    def observed_human(self, human_state: int, env_state: int, robot_action: int) -> int: ...

# --- sim (crates/py/src/sim.rs) ---------------------------------------------------------

class SimHuman:
    @property
    def sizes(self) -> tuple[int, int, int]: ...
    @property
    def kind(self) -> str: ...

def amm_human(b_x: NDArray[np.float64], t_x: NDArray[np.float64],
              pi: NDArray[np.float64],
              talk: tuple[float, float, float] | None = None) -> SimHuman: ...
def intent_human(pi: NDArray[np.float64], b_x: NDArray[np.float64],
                 landmark: NDArray[np.uint32], duration: NDArray[np.uint32],
                 next: NDArray[np.float64], counts: NDArray[np.bool_],
                 effects: list | None = None,
                 talk: tuple[float, float, float] | None = None) -> SimHuman: ...
def human_traces(task: FactoredTask, human: SimHuman, n_traces: int, length: int, seed: int,
                 finish_after: int | None = None, g: NDArray[np.uint32] | None = None
                 ) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64],
                            NDArray[np.int64]]: ...

# --- the closed loop (crates/py/src/closed_loop.rs) --------------------------------------

class Teammate:
    @property
    def kind(self) -> str: ...

def simulated_teammate(human: SimHuman) -> Teammate: ...
def external_teammate() -> Teammate: ...
def replayed_trace(actions: list[int], said: list[int] | None = None,
                   latent: list[int] | None = None) -> Teammate: ...

class CommRules:
    def __init__(self, threshold: float, gap: int, env_stride: int, near_cup: list[int],
                 unfilled: list[list[int]], commands: list[tuple[int, list[bool], list[int]]],
                 informs: list[tuple[int, int]], asks: list[int], blocks: list[list[int]],
                 next_of: list[list[int]]) -> None: ...
    def choose(self, state: tuple[int, int, int], probs: list[float], t: int,
               last_message: int | None = None, informed: list[int] = ...,
               stopped: bool = False) -> int | None: ...

class Policy:
    @property
    def kind(self) -> str: ...

def despot_policy(planner: Despot, model: Pomdp, interleaved: bool = True,
                  listen: bool = False, rules: CommRules | None = None) -> Policy: ...
def scripted_policy(actions: list[int], then: int | None = None) -> Policy: ...
def external_policy() -> Policy: ...

class Loop:
    def __init__(self, model: RobotPomdp | FactoredTask | Pomdp, policy: Policy,
                 teammate: Teammate | None, max_steps: int, seed: int,
                 safety_stop: bool = True, g: NDArray[np.uint32] | None = None,
                 belief: str = "exact", num_particles: int | None = None) -> None: ...
    @property
    def state(self) -> tuple[int, int, int] | int: ...
    @property
    def state_index(self) -> int: ...
    @property
    def human_view(self) -> int | None: ...
    @property
    def latent(self) -> int | None: ...
    @property
    def t(self) -> int: ...
    @property
    def done(self) -> bool: ...
    @property
    def max_steps(self) -> int: ...
    @property
    def stop_engaged(self) -> bool: ...
    @property
    def pending_action(self) -> int | None: ...
    @property
    def belief(self) -> NDArray[np.float64] | None: ...
    def plan(self) -> int: ...
    def step(self, human_action: int | None = None, said: int | None = None,
             robot_action: int | None = None
             ) -> tuple[int, bool, int | None, int | None, float, bool, int]: ...
    def finish(self) -> None: ...
    def record(self) -> dict: ...
