/*
 * _rotequil_speedups: the inner loops of the ULog and tlog fast paths, compiled.
 *
 * rotequil_logs.ingest.fast.ulog walks the message headers of a ULog data
 * section and gathers each topic's records, fast.tlog chains a tlog's records
 * and checks their CRCs; each loop has a pure numpy version there (the
 * reference these are tested against, and what runs when this module was not
 * built).  Nothing here knows what a topic or a stream is:
 *
 *   ulog_walk(data, start, limit, size_ok, rare, dpos, dsize, did, dts, opos)
 *       follows the 3-byte message headers from byte `start`, one message
 *       after the other, exactly as the numpy walk does; see its docstring.
 *   take(data, offsets, itemsize, out)
 *       copies the `itemsize` bytes at each byte offset of `data` into `out`,
 *       one record after the other.
 *   group_ids(ids, sizes, order)
 *       sorts a chunk's messages by id, stably, with each id's size range.
 *   time_stats_spans(ts, order, spans, largest)
 *       what the adapter keeps of the timestamps of a topic no mapping reads.
 *   tlog_chain(data, out), x25(data, starts, lengths, extra, out)
 *       the tlog fast path's record chain and its packets' CRCs.
 *
 * Every buffer is checked (sizes, formats, bounds) before it is read or
 * written: a bad argument raises ValueError or IndexError, never reads out of
 * bounds.  Only the Python buffer protocol is used (no numpy headers), so the
 * module builds with nothing but a C compiler and Python's headers.
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <string.h>

/* The uint16 and uint64 read from the file (little-endian) are copied as they lie: native order
 * must be little-endian (elsewhere the module is not built, and numpy's versions run). */
#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "_rotequil_speedups needs a little-endian machine"
#endif

/* One buffer argument: the object, whether it is written, its item size (0: any) and its name. */
typedef struct {
    PyObject *obj;
    int writable;
    Py_ssize_t itemsize;
    const char *name;
} BufferArg;

static void
release(Py_buffer *views, int n)
{
    while (n-- > 0)
        PyBuffer_Release(&views[n]);
}

/* Each of the n buffers of `args` into `views`, C-contiguous and of its item size; on failure the
 * ones acquired are released, ValueError is set and -1 returned. */
static int
acquire(Py_buffer *views, const BufferArg *args, int n)
{
    int i;
    for (i = 0; i < n; i++) {
        const int flags = PyBUF_C_CONTIGUOUS | (args[i].writable ? PyBUF_WRITABLE : 0);
        if (PyObject_GetBuffer(args[i].obj, &views[i], flags) < 0) {
            PyErr_Clear();
            PyErr_Format(PyExc_ValueError, "%s must be a contiguous%s buffer", args[i].name,
                         args[i].writable ? " writable" : "");
            release(views, i);
            return -1;
        }
        if (args[i].itemsize &&
            (views[i].itemsize != args[i].itemsize || views[i].len % args[i].itemsize != 0)) {
            PyErr_Format(PyExc_ValueError, "%s must hold items of %zd bytes", args[i].name,
                         args[i].itemsize);
            release(views, i + 1);
            return -1;
        }
    }
    return 0;
}

static PyObject *
none(void)
{
    Py_INCREF(Py_None);
    return Py_None;
}

PyDoc_STRVAR(ulog_walk_doc,
"ulog_walk(data, start, limit, size_ok, rare, dpos, dsize, did, dts, opos)\n"
"--\n\n"
"Walk the message headers of a ULog data section from byte `start`.\n\n"
"Each message is a little-endian uint16 payload size, a type byte and the\n"
"payload.  The walk stops at the first message that does not end by `limit`\n"
"(or whose header does not fit in `data`), at a data message ('D') whose\n"
"payload size is not marked in `size_ok` (65536 bytes, one per size) or at a\n"
"message whose type is neither 'D' nor marked in `rare` (256 bytes).  Data\n"
"messages' offsets go to `dpos` (int64), their sizes to `dsize` and their\n"
"message ids (the first two payload bytes) to `did` (uint16 each) and the\n"
"uint64 after the id (the timestamp, for a topic whose timestamp field comes\n"
"first; 0 when it would not lie inside `data`) to `dts`; the other messages'\n"
"offsets go to `opos` (int64).\n\n"
"Returns (n_data, n_other, anomaly, stop): the counts written, the offset of\n"
"the message that stopped the walk for its type or size (-1 when none) and\n"
"where the walk stopped.");

static PyObject *
ulog_walk(PyObject *self, PyObject *args)
{
    PyObject *o_data, *o_ok, *o_rare, *o_dpos, *o_dsize, *o_did, *o_dts, *o_opos;
    Py_ssize_t start, limit;
    Py_buffer v[8];
    PyObject *result = NULL;

    if (!PyArg_ParseTuple(args, "OnnOOOOOOO:ulog_walk", &o_data, &start, &limit, &o_ok, &o_rare,
                          &o_dpos, &o_dsize, &o_did, &o_dts, &o_opos))
        return NULL;
    const BufferArg want[8] = {
        {o_data, 0, 0, "data"}, {o_ok, 0, 0, "size_ok"}, {o_rare, 0, 0, "rare"}, {o_dpos, 1, 8, "dpos"},
        {o_dsize, 1, 2, "dsize"}, {o_did, 1, 2, "did"}, {o_dts, 1, 8, "dts"}, {o_opos, 1, 8, "opos"},
    };
    if (acquire(v, want, 8) < 0)
        return NULL;
    const Py_buffer *data = &v[0], *ok = &v[1], *rare = &v[2], *dpos = &v[3], *dsize = &v[4],
                    *did = &v[5], *dts = &v[6], *opos = &v[7];
    if (ok->len != 65536 || rare->len != 256) {
        PyErr_SetString(PyExc_ValueError, "size_ok must hold 65536 bytes and rare 256");
        goto done;
    }
    if (start < 0 || limit < 0) {
        PyErr_SetString(PyExc_ValueError, "start and limit must not be negative");
        goto done;
    }
    {
        const uint8_t *u8 = (const uint8_t *)data->buf;
        const uint8_t *size_ok = (const uint8_t *)ok->buf;
        const uint8_t *is_rare = (const uint8_t *)rare->buf;
        int64_t *d_out = (int64_t *)dpos->buf;
        uint16_t *s_out = (uint16_t *)dsize->buf;
        uint16_t *i_out = (uint16_t *)did->buf;
        uint64_t *t_out = (uint64_t *)dts->buf;
        int64_t *o_out = (int64_t *)opos->buf;
        const Py_ssize_t d_cap = dpos->len / 8, o_cap = opos->len / 8;
        const Py_ssize_t n = data->len;
        const Py_ssize_t lim = limit < n ? limit : n;
        Py_ssize_t pos = start, nd = 0, no = 0, anomaly = -1;
        int full = 0;

        if (dsize->len / 2 < d_cap || did->len / 2 < d_cap || dts->len / 8 < d_cap) {
            PyErr_SetString(PyExc_ValueError, "dsize, did and dts must hold as many items as dpos");
            goto done;
        }
        Py_BEGIN_ALLOW_THREADS
        while (pos + 3 <= n) {
            const Py_ssize_t size = (Py_ssize_t)u8[pos] | ((Py_ssize_t)u8[pos + 1] << 8);
            const Py_ssize_t next = pos + 3 + size;
            const uint8_t t = u8[pos + 2];
            if (next > lim)
                break;
            if (t == 'D') {
                if (!size_ok[size]) {
                    anomaly = pos;
                    break;
                }
                if (nd >= d_cap) {
                    full = 1;
                    break;
                }
                d_out[nd] = pos;
                s_out[nd] = (uint16_t)size;
                /* the id lies inside the message when it has 2 bytes (the fast path's size_ok marks
                 * no smaller size); a shorter one, never read inside the message, reads as id 0 */
                i_out[nd] = size >= 2 ? (uint16_t)(u8[pos + 3] | (u8[pos + 4] << 8)) : 0;
                if (pos + 13 <= n)
                    memcpy(t_out + nd, u8 + pos + 5, 8); /* little-endian file, little-endian machine */
                else
                    t_out[nd] = 0;
                nd++;
            } else if (is_rare[t]) {
                if (no >= o_cap) {
                    full = 1;
                    break;
                }
                o_out[no++] = pos;
            } else {
                anomaly = pos;
                break;
            }
            pos = next;
        }
        Py_END_ALLOW_THREADS
        if (full) {
            PyErr_SetString(PyExc_ValueError, "dpos or opos is too small for the messages walked");
            goto done;
        }
        result = Py_BuildValue("nnnn", nd, no, anomaly, pos);
    }
done:
    release(v, 8);
    return result;
}

PyDoc_STRVAR(take_doc,
"take(data, offsets, itemsize, out)\n"
"--\n\n"
"Copy the `itemsize` bytes at each byte offset of `data` (offsets: int64)\n"
"into `out`, record i at bytes [i * itemsize, (i + 1) * itemsize).  Raises\n"
"IndexError when a record does not lie inside `data` (nothing is copied\n"
"then) and ValueError when `out` is too small.");

static PyObject *
take(PyObject *self, PyObject *args)
{
    PyObject *o_data, *o_off, *o_out;
    Py_ssize_t itemsize;
    Py_buffer v[3];
    PyObject *result = NULL;

    if (!PyArg_ParseTuple(args, "OOnO:take", &o_data, &o_off, &itemsize, &o_out))
        return NULL;
    const BufferArg want[3] = {{o_data, 0, 0, "data"}, {o_off, 0, 8, "offsets"}, {o_out, 1, 0, "out"}};
    if (acquire(v, want, 3) < 0)
        return NULL;
    const Py_buffer *data = &v[0], *off = &v[1], *out = &v[2];
    if (itemsize <= 0) {
        PyErr_SetString(PyExc_ValueError, "itemsize must be positive");
        goto done;
    }
    {
        const uint8_t *src = (const uint8_t *)data->buf;
        uint8_t *dst = (uint8_t *)out->buf;
        const int64_t *at = (const int64_t *)off->buf;
        const Py_ssize_t count = off->len / 8;
        const Py_ssize_t last = data->len - itemsize; /* the largest offset a record can start at */
        Py_ssize_t i, bad = -1;

        if (count > out->len / itemsize) {
            PyErr_SetString(PyExc_ValueError, "out is too small for the records");
            goto done;
        }
        for (i = 0; i < count; i++) {
            if (at[i] < 0 || at[i] > last) {
                bad = i;
                break;
            }
        }
        if (bad >= 0) {
            PyErr_Format(PyExc_IndexError, "record %zd at byte %lld does not lie inside %zd bytes", bad,
                         (long long)at[bad], data->len);
            goto done;
        }
        Py_BEGIN_ALLOW_THREADS
        switch (itemsize) { /* the common fixed sizes as fixed-size copies */
        case 2:
            for (i = 0; i < count; i++)
                memcpy(dst + 2 * i, src + at[i], 2);
            break;
        case 8:
            for (i = 0; i < count; i++)
                memcpy(dst + 8 * i, src + at[i], 8);
            break;
        default:
            for (i = 0; i < count; i++)
                memcpy(dst + itemsize * i, src + at[i], (size_t)itemsize);
        }
        Py_END_ALLOW_THREADS
        result = none();
    }
done:
    release(v, 3);
    return result;
}

PyDoc_STRVAR(group_ids_doc,
"group_ids(ids, sizes, order)\n"
"--\n\n"
"Sort the messages by id, stably: `order` (int64, as many as `ids`) gets the\n"
"message indexes, each id's in file order, ids ascending (a counting sort).\n"
"`ids` and `sizes` are uint16 each.  Returns a list of (id, start, stop,\n"
"smallest size, largest size), one per id present, ids ascending: the id's\n"
"messages are order[start:stop].");

static PyObject *
group_ids(PyObject *self, PyObject *args)
{
    PyObject *o_ids, *o_sizes, *o_order;
    Py_buffer v[3];
    PyObject *result = NULL;
    Py_ssize_t *next = NULL;
    uint16_t *lo = NULL, *hi = NULL;

    if (!PyArg_ParseTuple(args, "OOO:group_ids", &o_ids, &o_sizes, &o_order))
        return NULL;
    const BufferArg want[3] = {{o_ids, 0, 2, "ids"}, {o_sizes, 0, 2, "sizes"}, {o_order, 1, 8, "order"}};
    if (acquire(v, want, 3) < 0)
        return NULL;
    const Py_buffer *ids = &v[0], *sizes = &v[1], *order = &v[2];
    {
        const uint16_t *id = (const uint16_t *)ids->buf, *sz = (const uint16_t *)sizes->buf;
        int64_t *out = (int64_t *)order->buf;
        const Py_ssize_t n = ids->len / 2;
        Py_ssize_t i, k, total = 0;

        if (sizes->len / 2 != n || order->len / 8 != n) {
            PyErr_SetString(PyExc_ValueError, "ids, sizes and order must hold as many items");
            goto done;
        }
        next = PyMem_Calloc(65536, sizeof(Py_ssize_t));
        lo = PyMem_Malloc(65536 * sizeof(uint16_t));
        hi = PyMem_Calloc(65536, sizeof(uint16_t));
        if (next == NULL || lo == NULL || hi == NULL) {
            PyErr_NoMemory();
            goto done;
        }
        memset(lo, 0xFF, 65536 * sizeof(uint16_t));
        for (i = 0; i < n; i++) { /* counts, smallest and largest size per id */
            next[id[i]]++;
            if (sz[i] < lo[id[i]])
                lo[id[i]] = sz[i];
            if (sz[i] > hi[id[i]])
                hi[id[i]] = sz[i];
        }
        result = PyList_New(0);
        if (result == NULL)
            goto done;
        for (k = 0; k < 65536; k++) { /* counts -> starts; one tuple per id present */
            const Py_ssize_t count = next[k];
            if (count == 0)
                continue;
            PyObject *row = Py_BuildValue("nnnii", k, total, total + count, (int)lo[k], (int)hi[k]);
            if (row == NULL || PyList_Append(result, row) < 0) {
                Py_XDECREF(row);
                Py_CLEAR(result);
                goto done;
            }
            Py_DECREF(row);
            next[k] = total;
            total += count;
        }
        for (i = 0; i < n; i++)
            out[next[id[i]]++] = i;
    }
done:
    PyMem_Free(next);
    PyMem_Free(lo);
    PyMem_Free(hi);
    release(v, 3);
    return result;
}

/* The statistics of ts[idx[j]] for j in [0, m) as time_stats_spans gives them (NULL: IndexError). */
static PyObject *
stats_of(const uint64_t *t, Py_ssize_t n, const int64_t *idx, Py_ssize_t m, uint64_t largest)
{
    Py_ssize_t j, n_absurd = 0, n_sane = 0;
    uint64_t lo = 0, hi = 0, first = 0, last = 0;
    int ordered = 1;

    for (j = 0; j < m; j++) {
        if (idx[j] < 0 || idx[j] >= n) {
            PyErr_Format(PyExc_IndexError, "index %lld out of %zd timestamps", (long long)idx[j], n);
            return NULL;
        }
        const uint64_t value = t[idx[j]];
        if (value > largest) {
            n_absurd++;
            continue;
        }
        if (value == 0)
            continue;
        if (n_sane == 0) {
            lo = hi = first = value;
        } else {
            if (value < last)
                ordered = 0;
            if (value < lo)
                lo = value;
            if (value > hi)
                hi = value;
        }
        last = value;
        n_sane++;
    }
    return Py_BuildValue("nnKKKKO", n_absurd, n_sane, (unsigned long long)lo, (unsigned long long)hi,
                         (unsigned long long)first, (unsigned long long)last, ordered ? Py_True : Py_False);
}

PyDoc_STRVAR(time_stats_spans_doc,
"time_stats_spans(ts, order, spans, largest)\n"
"--\n\n"
"Statistics of the timestamps ts[order[a:b]] (uint64 ts, int64 indexes\n"
"order), in the order of `order`, for each (a, b) of `spans` (a list of\n"
"pairs).  A timestamp is sane when it is neither 0 nor above `largest`.\n"
"Returns a list with one (n_absurd, n_sane, smallest, largest, first, last,\n"
"ordered) per span: how many are above `largest`, how many are sane, the\n"
"smallest and largest sane one, the first and last sane one, and whether the\n"
"sane ones never decrease (the four values are 0 when none is sane).");

static PyObject *
time_stats_spans(PyObject *self, PyObject *args)
{
    PyObject *o_ts, *o_order, *o_spans;
    unsigned long long largest;
    Py_buffer v[2];
    PyObject *result = NULL, *seq = NULL;

    if (!PyArg_ParseTuple(args, "OOOK:time_stats_spans", &o_ts, &o_order, &o_spans, &largest))
        return NULL;
    const BufferArg want[2] = {{o_ts, 0, 8, "ts"}, {o_order, 0, 8, "order"}};
    if (acquire(v, want, 2) < 0)
        return NULL;
    const Py_buffer *ts = &v[0], *order = &v[1];
    seq = PySequence_Fast(o_spans, "spans must be a sequence of (start, stop) pairs");
    if (seq == NULL)
        goto done;
    {
        const Py_ssize_t k = PySequence_Fast_GET_SIZE(seq), m = order->len / 8;
        const int64_t *idx = (const int64_t *)order->buf;
        Py_ssize_t i;

        result = PyList_New(k);
        if (result == NULL)
            goto done;
        for (i = 0; i < k; i++) {
            Py_ssize_t a, b;
            PyObject *row;
            if (!PyArg_ParseTuple(PySequence_Fast_GET_ITEM(seq, i), "nn", &a, &b)) {
                Py_CLEAR(result);
                goto done;
            }
            if (a < 0 || b < a || b > m) {
                PyErr_Format(PyExc_IndexError, "span (%zd, %zd) out of %zd indexes", a, b, m);
                Py_CLEAR(result);
                goto done;
            }
            row = stats_of((const uint64_t *)ts->buf, ts->len / 8, idx + a, b - a, (uint64_t)largest);
            if (row == NULL) {
                Py_CLEAR(result);
                goto done;
            }
            PyList_SET_ITEM(result, i, row);
        }
    }
done:
    Py_XDECREF(seq);
    release(v, 2);
    return result;
}

PyDoc_STRVAR(tlog_chain_doc,
"tlog_chain(data, out)\n"
"--\n\n"
"Offsets of the tlog records chained from byte 0 to the end of `data`.\n\n"
"A record is an 8-byte arrival stamp and a MAVLink packet: marker 0xFE\n"
"(MAVLink 1, 6 header bytes) or 0xFD (MAVLink 2, 10 header bytes, 13 more\n"
"when its signed flag is set), the payload length, ..., payload, 2 CRC\n"
"bytes.  Each record must hold at least 18 bytes and start with a marker,\n"
"and the last must end at the end of `data`.  The offsets go to `out`\n"
"(int64, at least len(data) // 18 + 1 items).  Returns how many, or -1 when\n"
"the chain breaks (the file is not a clean chain of records).");

static PyObject *
tlog_chain(PyObject *self, PyObject *args)
{
    PyObject *o_data, *o_out;
    Py_buffer v[2];
    PyObject *result = NULL;

    if (!PyArg_ParseTuple(args, "OO:tlog_chain", &o_data, &o_out))
        return NULL;
    const BufferArg want[2] = {{o_data, 0, 0, "data"}, {o_out, 1, 8, "out"}};
    if (acquire(v, want, 2) < 0)
        return NULL;
    {
        const uint8_t *b = (const uint8_t *)v[0].buf;
        int64_t *at = (int64_t *)v[1].buf;
        const Py_ssize_t n = v[0].len, cap = v[1].len / 8;
        Py_ssize_t pos = 0, k = 0;

        if (cap < n / 18 + 1) {
            PyErr_SetString(PyExc_ValueError, "out must hold len(data) // 18 + 1 items");
            goto done;
        }
        if (n < 16)
            k = -1;
        while (k >= 0 && pos != n) {
            if (pos + 18 > n || (b[pos + 8] != 0xFE && b[pos + 8] != 0xFD)) {
                k = -1;
                break;
            }
            const int v2 = b[pos + 8] == 0xFD;
            const Py_ssize_t signed_len = (v2 && (b[pos + 10] & 1)) ? 13 : 0;
            at[k++] = pos;
            pos += 8 + (v2 ? 10 : 6) + (Py_ssize_t)b[pos + 9] + 2 + signed_len;
            if (pos > n)
                k = -1;
        }
        result = PyLong_FromSsize_t(k);
    }
done:
    release(v, 2);
    return result;
}

PyDoc_STRVAR(x25_doc,
"x25(data, starts, lengths, extra, out)\n"
"--\n\n"
"The X.25 CRC (MAVLink's, pymavlink's x25crc) of the `lengths[i]` bytes of\n"
"`data` from `starts[i]` followed by the byte `extra[i]`, for each packet i,\n"
"into `out` (uint16).  `starts` and `lengths` are int64, `extra` uint8.\n"
"Raises IndexError when a packet does not lie inside `data`.");

static PyObject *
x25(PyObject *self, PyObject *args)
{
    PyObject *o_data, *o_starts, *o_lengths, *o_extra, *o_out;
    Py_buffer v[5];
    PyObject *result = NULL;

    if (!PyArg_ParseTuple(args, "OOOOO:x25", &o_data, &o_starts, &o_lengths, &o_extra, &o_out))
        return NULL;
    const BufferArg want[5] = {
        {o_data, 0, 0, "data"}, {o_starts, 0, 8, "starts"}, {o_lengths, 0, 8, "lengths"},
        {o_extra, 0, 0, "extra"}, {o_out, 1, 2, "out"},
    };
    if (acquire(v, want, 5) < 0)
        return NULL;
    const Py_buffer *data = &v[0], *starts = &v[1], *lengths = &v[2], *extra = &v[3], *out = &v[4];
    {
        const uint8_t *b = (const uint8_t *)data->buf, *ex = (const uint8_t *)extra->buf;
        const int64_t *st = (const int64_t *)starts->buf, *ln = (const int64_t *)lengths->buf;
        uint16_t *crc_out = (uint16_t *)out->buf;
        const Py_ssize_t n = starts->len / 8;
        Py_ssize_t i;

        if (lengths->len / 8 != n || extra->len != n || out->len / 2 != n) {
            PyErr_SetString(PyExc_ValueError, "starts, lengths, extra and out must hold as many items");
            goto done;
        }
        for (i = 0; i < n; i++) {
            if (st[i] < 0 || ln[i] < 0 || st[i] > (int64_t)data->len - ln[i]) {
                PyErr_Format(PyExc_IndexError, "packet %zd does not lie inside %zd bytes", i, data->len);
                goto done;
            }
        }
        for (i = 0; i < n; i++) {
            uint16_t crc = 0xFFFF;
            const uint8_t *p = b + st[i];
            int64_t j;
            for (j = 0; j <= ln[i]; j++) {
                uint8_t tmp = (uint8_t)((j < ln[i] ? p[j] : ex[i]) ^ (crc & 0xFF));
                tmp ^= (uint8_t)(tmp << 4);
                crc = (uint16_t)((crc >> 8) ^ ((uint16_t)tmp << 8) ^ ((uint16_t)tmp << 3) ^ (tmp >> 4));
            }
            crc_out[i] = crc;
        }
        result = none();
    }
done:
    release(v, 5);
    return result;
}

static PyMethodDef methods[] = {
    {"ulog_walk", ulog_walk, METH_VARARGS, ulog_walk_doc},
    {"take", take, METH_VARARGS, take_doc},
    {"group_ids", group_ids, METH_VARARGS, group_ids_doc},
    {"time_stats_spans", time_stats_spans, METH_VARARGS, time_stats_spans_doc},
    {"tlog_chain", tlog_chain, METH_VARARGS, tlog_chain_doc},
    {"x25", x25, METH_VARARGS, x25_doc},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_rotequil_speedups",
    "Compiled inner loops of rotequil-logs' ULog and tlog fast paths (the numpy versions are the reference).",
    -1, methods, NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC
PyInit__rotequil_speedups(void)
{
    return PyModule_Create(&module);
}
