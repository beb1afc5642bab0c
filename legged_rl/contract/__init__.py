"""The policy metadata contract: what an exported ONNX file promises about its inputs and outputs.

Its schema sits below the three that read it: the env's command terms (which write their `command`
block), the exporters (which write the whole contract) and the evaluator (which reads and checks
it). Plain Python and numpy, no torch, importing nothing of legged_rl above it:

- `rules`: ContractError, the value rules (is_number, is_int, is_range) and limits, the checks of
  generic fields (names, per-joint numbers, terms, time steps) and `KindSchema`;
- `velocity`, `motion`, `prompt`: each command kind's part of the contract: its key names, block
  builders and checks of its `command.params` and of the fields only it fills;
- `kinds`: the command kinds by name (`kind_schema`), the built-ins and any registered since;
- `schema`: the `Contract` itself: its fields, versions, metadata keys, reading (older versions
  upgraded) and validation, which checks the generic fields and hands the rest to the kind.

`docs/contract.md` describes every field (type, units, frame, since which version).
"""
