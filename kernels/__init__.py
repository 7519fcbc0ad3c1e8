"""Warp device code for froxwarp (installed as ``froxwarp.kernels``).

One module per pipeline stage; kernels know nothing about files, plots or the command line.
Host classes in :mod:`froxwarp` own the arrays and launch these kernels.
"""
