"""Order statistics on one thread's segment of a scratch array: k-th smallest, median, integer sort.

Used per froxel (one thread each) by classification (median / MAD) and reduction (median colour and
depth). A froxel's rays occupy CSR positions ``[begin, end)``; its thread copies the values it needs into
the same positions of a scratch array of length ``num_rays``, so segments never overlap and any number
of rays works (no fixed-size local buffer). Quickselect with a median-of-three pivot and Hoare
partitioning is O(n) expected and handles repeated values; the pivot choice depends only on the data,
so every result is identical run to run and device to device.
"""

import warp as wp

wp.set_module_options({"enable_backward": False})


@wp.func
def select_kth(a: wp.array(dtype=wp.float32), lo: wp.int32, hi: wp.int32, k: wp.int32) -> wp.float32:
    """The ``k``-th smallest (0-based) of ``a[lo:hi]``; partially reorders the segment in place.

    On return ``a[lo + k]`` holds it, everything before is ≤ and everything after is ≥.
    """
    left = lo
    right = hi - 1
    target = lo + k
    while left < right:
        mid = left + (right - left) / 2
        x = a[left]
        y = a[mid]
        z = a[right]
        pivot = wp.max(wp.min(x, y), wp.min(wp.max(x, y), z))
        i = left
        j = right
        while i <= j:
            while a[i] < pivot:
                i += 1
            while a[j] > pivot:
                j -= 1
            if i <= j:
                t = a[i]
                a[i] = a[j]
                a[j] = t
                i += 1
                j -= 1
        if target <= j:
            right = j
        elif target >= i:
            left = i
        else:
            break
    return a[target]


@wp.func
def segment_median(a: wp.array(dtype=wp.float32), lo: wp.int32, n: wp.int32) -> wp.float64:
    """Median of ``a[lo:lo+n]`` (n ≥ 1): the middle value, or the mean of the two middle values for even n."""
    if n % 2 == 1:
        return wp.float64(select_kth(a, lo, lo + n, (n - 1) / 2))
    half = n / 2
    x = select_kth(a, lo, lo + n, half - 1)
    y = a[lo + half]
    for p in range(lo + half + 1, lo + n):
        y = wp.min(y, a[p])
    return (wp.float64(x) + wp.float64(y)) * wp.float64(0.5)


@wp.func
def _sift_down(a: wp.array(dtype=wp.int32), lo: wp.int32, start: wp.int32, end: wp.int32):
    root = start
    while 2 * root + 1 < end:
        child = 2 * root + 1
        if child + 1 < end and a[lo + child] < a[lo + child + 1]:
            child += 1
        if a[lo + root] < a[lo + child]:
            t = a[lo + root]
            a[lo + root] = a[lo + child]
            a[lo + child] = t
            root = child
        else:
            break


@wp.func
def heap_sort(a: wp.array(dtype=wp.int32), lo: wp.int32, n: wp.int32):
    """Sort ``a[lo:lo+n]`` ascending in place (heap sort: O(n log n), no extra memory)."""
    start = n / 2 - 1
    while start >= 0:
        _sift_down(a, lo, start, n)
        start -= 1
    end = n - 1
    while end > 0:
        t = a[lo]
        a[lo] = a[lo + end]
        a[lo + end] = t
        _sift_down(a, lo, 0, end)
        end -= 1
