"""What a person reads: figures (``plots``; the study's error figures, ``study_figures``), machine
drawings (``drawings``), text/HTML tables (``tables``) and the pieces every HTML page shares
(``html``), drawn from the result objects of :mod:`redkin.analysis` and :mod:`redkin.design`.

Matplotlib is imported here and in the layers above only (never by a computing module). This
layer imports the analyses, ``model``, ``outputs`` and the layers below; ``report``, ``explore``,
``physics`` and the command line import it. Nothing is re-exported here: import from the module
(``from redkin.render.plots import convergence``).
"""
