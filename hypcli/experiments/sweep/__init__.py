"""`hyp sweep SPEC`: an experiment as a grid of stage cells, run as Ray tasks.

A spec (YAML; packaged ones in hypcli/specs/) names a runs folder, variables, grid axes and
stages:

    name: doormultikey-demo
    runs: runs/minigrid-demo           # relative to where `hyp sweep` runs
    vars: {steps: 25000}               # names for the templates; `--set steps=50000` overrides
    axes: {seed: [0, 1], method: [perfect, cnn]}
    stages:
      - name: labeled                  # one cell (no `over`): folder RUNS/labeled
        type: collect-minigrid
        params: {seeds: [0]}
      - name: agent
        type: run-agent
        over: [method, seed]           # one cell per combination: RUNS/agent/<key>
        axes: {seed: [0]}              # this stage's own values for an axis (optional)
        key: "{method}-s{seed}"        # the cell's folder name (default: method-perfect_seed-0)
        params:
          method: "{method}"           # "{expr}" alone keeps the value's type;
          task_seed: "{3 + seed % 7}"  # expressions: + - * // % on numbers, vars and axes
          steps: "{steps}"
          classifiers: {ref: classifiers, optional: true}
      - name: report
        type: report

A parameter `{ref: STAGE}` is the output of the cell of STAGE whose axis values match this
cell's on the axes both share (`where: {axis: value}` adds or overrides matches). It makes the
cell depend on that one: `many: true` takes every match as a list, `optional: true` gives null
when none matches, `as: folder` gives STAGE's folder and depends on all its cells. `after:
[STAGE, ...]` adds dependencies without a parameter; a report depends on every earlier stage.

Each cell runs as a Ray task with one CPU and one torch thread, calling the stage function
(hypcli.experiments.stages.table). Dependencies are Ray object refs, so a cell starts when its
inputs exist, on any node. Markers in RUNS/.sweep/cells/ record each cell's resolved config: a cell
whose done-marker matches its config (and whose inputs are unchanged) is skipped, so a killed
sweep started again redoes only unfinished cells. A cell clears only a folder the sweep itself
started for it: one that holds anything else (a run made by hand, say) is refused, never
deleted. A failing cell is retried once by Ray, then reported with its error; cells that need
it are reported blocked, the others finish.

`run_experiment` runs a grid of cells the same way in this process, without Ray: the
Montezuma commands are such grids (hypcli.experiments.stages.montezuma.commands).

The engine's parts: `spec` (reading and checking a spec), `templates` (its `{expr}`
parameters), `plan` (cells, refs, digests, estimates), `execute` (one cell and its markers),
`driver` (the Ray run and its record), `live` (the terminal view) and `experiment` (a grid in
this process).
"""
