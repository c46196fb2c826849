"""The paper's figures, each a task composing upstream stage outputs into a PNG and its caption."""
