"""The paper's study on top of the engine: scenarios, one run with its summary, batches of
runs, tracking metrics, figures and the report."""
