# The runs still to make for the paper's claims, in the order the cores take them. The budget page
# results/BUDGET.md is generated from this plan and the run folders:
#   python -m torchrl_cvae.analysis.run_budget            (--check: exit 1 if it is out of date)
# Each entry: an experiment folder of results/, a task, algorithms, seeds, the env steps of each
# run (the random phase included), and optionally a gate, a precision (fp32 unless it says bf16)
# and the run folder pattern under the experiment (default runs/{algorithm}/seed{seed}; with
# variants, one run per variant, {variant} in the pattern).
- experiment: paper150_bf16
  why: learning unchanged in bf16? (the rule is on its page)
  task: inverted_pendulum
  algorithms: [cvae_mbpo, mbpo, cvae_no_adapt, ampo]
  precision: bf16
  runs: runs/inverted_pendulum/{algorithm}/seed{seed}
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  env_steps: 5000
- experiment: paper150_bf16
  why: learning unchanged in bf16? (the rule is on its page)
  task: hopper
  algorithms: [sac]
  precision: bf16
  runs: runs/hopper/{algorithm}/seed{seed}
  seeds: [0, 1, 2, 3, 4]
  env_steps: 30000
- experiment: paper150_hopper_bf16
  why: claim (b), in bf16
  task: hopper
  algorithms: [cvae_mbpo, mbpo]
  precision: bf16
  seeds: [0, 1, 2, 3, 4]
  env_steps: 30000
- experiment: paper150_hopper
  why: claim (b), float32 (its model-based runs moved to paper150_hopper_bf16)
  task: hopper
  algorithms: [sac]
  seeds: [0, 1, 2, 3, 4]
  env_steps: 30000
- experiment: paper150_inverted_pendulum_10seeds
  why: learning unchanged with stacked seeds (seeds 0-4); claims (a), (c) at 10 seeds
  task: inverted_pendulum
  algorithms: [cvae_mbpo, mbpo, sac, cvae_no_adapt, ampo]
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  env_steps: 5000
- experiment: paper150_inverted_pendulum_10seeds
  why: the learning-unchanged control, one process per seed (seeds 0-4, then 5-9 to replicate)
  task: inverted_pendulum
  algorithms: [cvae_mbpo]
  runs: runs_single/{algorithm}/seed{seed}
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  env_steps: 5000
- experiment: paper150_reacher3d
  why: Fig. 9, claim (a)
  task: reacher3d
  algorithms: [cvae_mbpo, mbpo, sac, cvae_no_adapt]
  seeds: [0, 1, 2, 3, 4]
  env_steps: 15000
- experiment: paper150_pusher
  why: Fig. 9, claim (a)
  task: pusher
  algorithms: [cvae_mbpo, mbpo, sac, cvae_no_adapt]
  seeds: [0, 1, 2, 3, 4]
  env_steps: 15000
- experiment: paper150_reacher_10seeds
  why: claims (a), (c), (e) at 10 seeds
  task: reacher
  algorithms: [cvae_mbpo, mbpo, sac, cvae_no_adapt, ampo]
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  env_steps: 10000
- experiment: paper150_swimmer_10seeds
  why: claim (c), Fig. 11a
  task: swimmer
  algorithms: [cvae_mbpo, cvae_no_adapt]
  precision: bf16
  seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
  env_steps: 10000
- experiment: paper150_swimmer_10seeds
  why: Fig. 11a baselines
  task: swimmer
  algorithms: [mbpo, sac]
  precision: bf16
  seeds: [0, 1, 2, 3, 4]
  env_steps: 10000
- experiment: paper150_gate_xi
  why: the gate's threshold (MACURA's xi)
  task: hopper
  algorithms: [cvae_mbpo]
  gate: macura
  variants: [xi0.3, xi3, xi30]
  runs: runs/hopper/{algorithm}_{variant}/seed{seed}
  seeds: [0, 1, 2]
  env_steps: 15000
- experiment: paper150_gate_xi
  why: ungated runs of the same k, against the gated ones
  task: hopper
  algorithms: [cvae_mbpo]
  variants: [ungated]
  runs: runs/hopper/{algorithm}_{variant}/seed{seed}
  seeds: [0, 1, 2]
  env_steps: 15000
- experiment: paper150_gate_xi
  why: the gate's threshold (MACURA's xi)
  task: reacher
  algorithms: [cvae_mbpo]
  gate: macura
  variants: [xi0.3, xi3, xi30]
  runs: runs/reacher/{algorithm}_{variant}/seed{seed}
  seeds: [0, 1, 2]
  env_steps: 10000
- experiment: paper150_gate_xi
  why: ungated runs of the same k, against the gated ones
  task: reacher
  algorithms: [cvae_mbpo]
  variants: [ungated]
  runs: runs/reacher/{algorithm}_{variant}/seed{seed}
  seeds: [0, 1, 2]
  env_steps: 10000
