"""Claims about the loop that runs, and how each is established (``interception verify``).

``boxes``: branch and bound over boxes with rigorous ball arithmetic
(python-flint ``arb``); ``enclose``: natural and mean-value enclosures;
``sampled``: the certified sampling period; ``claims``: every claim with its
method, status and figures; ``report``: the text and JSON report and the
committed record. The expressions come from ``derivations`` (sympy), so this
package needs the ``verify`` extra; the controller never imports it.
"""
