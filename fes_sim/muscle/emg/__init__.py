"""EMG-driven voluntary activation: raw EMG to envelope, envelope to activation, a muscle's drive.

- :mod:`~fes_sim.muscle.emg.envelope`: band-pass, rectification, low-pass, / MVC,
  causal and block-wise exact (scipy.signal, imported when first used);
- :mod:`~fes_sim.muscle.emg.activation`: the neural activation recursion and the
  non-linear muscle activation (Lloyd & Besier 2003; Buchanan et al. 2004);
- :mod:`~fes_sim.muscle.emg.voluntary`: a scenario muscle's ``voluntary`` block
  and its EMG file.

How the activation drives each force model family, and combines with
stimulation, is in docs/emg.md and the families' modules.
"""
