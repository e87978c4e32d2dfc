"""The per-tick maths of the simulator and its controllers, written once for both backends.

Every function here runs two ways from the same source:

* **uncompiled**, as plain Python: the reference backend calls them from the Python classes
  (:class:`~crane_dynamics.gait.TimedGait`, :class:`~crane_dynamics.controllers.pd.PDController`,
  :class:`~crane_dynamics.controllers.hf.HFController`, :func:`~crane_dynamics.gait.gravity_compensation`),
  which keep the validation, the messages and the extension hooks;
* **compiled** by numba (:func:`crane_dynamics.fast.jit.kernels`): the fast backend runs whole chunks of quiet
  control periods inside one compiled call (:func:`~crane_dynamics.kernels.single_support.timed_ticks`) and
  stops, with a status code, where the reference code must decide.

So they keep to what numba compiles and caches: module-level functions over floats, ints and arrays;
outputs written into arrays they are given; status codes returned, never exceptions; settings read by name
(``g["step_time_s"]``: a numpy structured record when compiled, :data:`~crane_dynamics.kernels.records`;
any mapping with those keys, e.g. a dataclass's ``vars()``, in plain Python); no classes, dicts, f-strings or
calls into Python objects. Arrays are indexed one axis at a time (``m[r][c]``), so that plain Python may pass
lists, which it indexes faster than numpy arrays. A function calls the others by their module-level names,
and the kernel modules import no function from elsewhere but the generated dynamics
(:mod:`crane_dynamics.fast.pinned_dynamics`), which the compiled set rebinds to the dynamics of the model in
use.
"""
