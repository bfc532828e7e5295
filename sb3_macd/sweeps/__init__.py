"""Sweeps: grids of runs and hyperparameter search as Ray Tune trials (``train.py --sweep`` / ``--tune``).

A **sweep spec** (YAML, see ``sb3_macd/sweeps/paper.yaml``) lists cells; every cell is trained once per method
and seed, as one Ray Tune trial writing an ordinary run folder ``<sweep dir>/<cell>_<method>_s<seed>/``::

    name: smoke                 # the sweep folder: runs/sweeps/<name>
    methods: [macd, transfer]   # every cell, unless it says otherwise
    seeds: [0, 1]
    pick_episodes: 300          # validation episodes that choose a cell's model (the checkpoint rule)
    defaults: {timesteps: 4000} # settings every cell starts from
    cells:
      - name: nav{team}         # {team} is required when team is a list: one cell per team size
        env: navigation
        team: [3, 4]            # navigation: N; predator-prey: "PvQ"
        config: navigation_{method}.yaml    # beside the spec, else sb3_macd/configs/
        timesteps: 4000
      - name: nav6
        team: 6
        init_from: nav4         # another cell (same method and seed): waits for it, starts from its chosen model

A cell also takes the config settings of ``train.py`` (``curriculum``, ``n_envs``, ``eval_freq``, ...; mappings
``env_kwargs`` / ``policy_kwargs`` / ``algo_kwargs`` are merged into the config's), ``methods`` / ``seeds`` of
its own, and ``table: false`` to keep it out of ``evaluate.py --sweep`` (by default a cell is left out when
another cell of the same team size warm-starts from it: a stage of a chain).

``train.py --sweep SPEC --status`` prints where every cell stands (done, changed since it finished, in progress,
failed, waiting) from the run folders alone, and starts nothing.

Resuming is the same command: a finished cell (``sweep_cell.json`` with the same resolved config) reports its
result and returns; an unfinished one continues from its newest checkpoint. Trials start in dependency order and
a waiting trial holds its slot, so a dependency is always running or done before its dependants run.

- :mod:`~sb3_macd.sweeps.spec`: the spec, its cells and their resolved configs
- :mod:`~sb3_macd.sweeps.trial`: one trial (train, resume, choose the model)
- :mod:`~sb3_macd.sweeps.driver`: Ray Tune running the cells
- :mod:`~sb3_macd.sweeps.search`: hyperparameter search
- :mod:`~sb3_macd.sweeps.tables`: Tables I and II from the chosen models

The YAML specs beside these modules (``paper.yaml``, ``smoke.yaml``, ``tune_navigation.yaml``) ship with the package.
"""

from sb3_macd.sweeps.driver import ready_cells, run_sweep
from sb3_macd.sweeps.search import apply_params, load_search, load_searches, run_search
from sb3_macd.sweeps.spec import (
    CHOSEN,
    DONE_FILE,
    FAILED_FILE,
    Cell,
    SpecError,
    load_sweep,
    read_yaml,
    resolve_cell_config,
    team_label,
)
from sb3_macd.sweeps.tables import (
    BASELINE,
    TABLES,
    cached_evaluation,
    evaluate_cell,
    how_measured,
    paper_tables,
    read_cells,
    recorded_entries,
    sweep_curves_plot,
    sweep_tables,
)
from sb3_macd.sweeps.trial import cell_status, finished_record, newest_checkpoint, newest_run_state, run_cell, sweep_status

__all__ = [
    "BASELINE", "CHOSEN", "DONE_FILE", "FAILED_FILE", "TABLES", "Cell", "SpecError", "apply_params", "cell_status",
    "cached_evaluation", "evaluate_cell", "finished_record", "how_measured", "load_search", "load_searches",
    "load_sweep", "newest_checkpoint", "newest_run_state", "paper_tables", "read_cells", "read_yaml", "ready_cells",
    "recorded_entries", "resolve_cell_config", "run_cell", "run_search", "run_sweep", "sweep_curves_plot", "sweep_status",
    "sweep_tables", "team_label",
]  # fmt: skip
