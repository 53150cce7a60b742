# The compiled kernels: one extension module per job (see engine/__init__.py).
engine_modules = ['_tin', '_raster', '_fixed', '_mesh_kernels', '_ddt', '_model', '_periodic_raster']
foreach name : engine_modules
  if fs.exists(name + '.pyx')
    py.extension_module(
      name,
      name + '.pyx',
      cython_args: cython_args,
      c_args: c_args,
      dependencies: np_dep,
      install: true,
      subdir: 'surfopt/engine',
    )
  endif
endforeach
