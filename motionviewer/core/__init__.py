"""Pure numpy/scipy core of motionviewer: readers, kinematics, pre-processing, DTW,
sparse decomposition, synthesis and metrics. Never imports Qt, PyVista or matplotlib."""
