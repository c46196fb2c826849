"""Pipeline stages: one module per task, each a pure function of its inputs and params."""
