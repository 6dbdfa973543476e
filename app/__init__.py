"""millforce's shell: the live loop, the API server, the 3D scene, the command line.

Importing it caps the BLAS thread pool at one thread (unless OPENBLAS_NUM_THREADS or OMP_NUM_THREADS is
set already): the service does linear algebra only on tiny matrices (the design's roots, 30 times a
second), where a multi-threaded BLAS gains nothing, while its idle worker threads spin on the second
core of a 2-core machine, the one the web server and the browser need. It must happen before numpy is
imported, which is why it sits here.
"""

import os as _os

if "OMP_NUM_THREADS" not in _os.environ:
    _os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
