"""The paper's experiment matrix: cells, presets, engines, result tables and figures."""
