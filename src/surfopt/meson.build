# The pure-Python package is installed as it stands in the source tree; the compiled kernels
# are built in engine/ (meson.build there).
install_subdir(
  '.',
  install_dir: py.get_install_dir() / 'surfopt',
  exclude_files: ['meson.build', 'engine/meson.build', 'engine/periodic/meson.build'],
  exclude_directories: ['__pycache__', 'engine/__pycache__'],
)
subdir('engine')
