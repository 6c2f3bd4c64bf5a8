"""The paper's objective evaluation: Table 2 and Figures 3 to 5 on the test split (:mod:`.evaluate`), and
the model-selection experiments of Table 1 and Figure 1 (:mod:`.experiments`)."""
