project(
  'surfopt',
  'c', 'cython',
  version: '0.1.0',
  license: 'MIT',
  meson_version: '>= 1.1.0',
  default_options: ['buildtype=release', 'b_ndebug=if-release', 'c_std=c11'],
)

py = import('python').find_installation(pure: false)
fs = import('fs')

# NumPy's headers, from the NumPy the build runs with (as SciPy and scikit-image do).
# A relative path when NumPy sits inside the source tree (a .venv in the checkout), which meson
# would refuse as an absolute one.
incdir_numpy = run_command(py, ['-c', '''import os
import numpy as np
try:
    incdir = os.path.relpath(np.get_include())
except ValueError:
    incdir = np.get_include()
print(incdir)'''], check: true).stdout().strip()
np_dep = declare_dependency(include_directories: include_directories(incdir_numpy))

# Directives are set here once: off for speed in a normal build, on in a debug build
# (`-Csetup-args=-Ddebug-checks=true`), where an index out of range raises instead of
# reading or writing past an array.
if get_option('debug-checks')
  directives = 'boundscheck=True,wraparound=True,initializedcheck=True'
  debug_define = ['-DSURFOPT_DEBUG_CHECKS=1']
else
  directives = 'boundscheck=False,wraparound=False,initializedcheck=False'
  debug_define = []
endif
cython_args = [
  '-X', directives + ',cdivision=False,language_level=3,embedsignature=True',
  '-I', meson.current_source_dir() / 'src',
]
# Floating point as numba computed it: no contraction into fused multiply-adds, so results
# are the same bits on every machine; -fwrapv as CPython builds extensions.
c_args = [
  '-DNPY_NO_DEPRECATED_API=NPY_1_7_API_VERSION', '-ffp-contract=off', '-fwrapv',
  '-fno-strict-aliasing', '-Wno-unused-function', '-Wno-maybe-uninitialized',
] + debug_define

subdir('src/surfopt')
