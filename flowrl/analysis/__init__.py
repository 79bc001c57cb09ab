"""The pre-registered statistical analysis of a ``flowrl-train`` sweep, behind ``flowrl-compare``.

* :mod:`flowrl.analysis.plan`: the plan file (setting, seeds, comparisons, claims), loaded and checked;
* :mod:`flowrl.analysis.values`: one value per completed run (final eval score, late training score);
* :mod:`flowrl.analysis.stats`: Welch's t-test with its confidence interval, Hedges' g, Holm's correction;
* :mod:`flowrl.analysis.comparisons`: the plan's comparison families tested, and the verdict rules;
* :mod:`flowrl.analysis.report`: the Markdown and JSON of the result.
"""
