/* world._chipmunk_calls: the world's per-tick calls into chipmunk, compiled (bitwise the Python's).
 *
 * Two pieces of world/world.py run here when this module is built, each computing the Python
 * reference's expressions in the same order with one rounding per operation (compiled with
 * -ffp-contract=off, so no a*b+c becomes a fused multiply-add; cos, sin and exp are the C
 * library's, which is what math.cos, math.sin and math.exp call):
 *
 *   - RobotDrive: the robot's velocity update, installed as the body's chipmunk velocity
 *     function (World._robot_velocity_func in Python: the exact solution of the viscous
 *     dv/dt = F/m - c v over a substep, the held force along the heading, and its angular
 *     twin).  Called by cpSpaceStep with no Python in between.
 *   - RayCaster: World.ray_distances (the point query that rules out every cast, the 12
 *     segment queries, the fraction -> rim distance).
 *   - BodyGroup: chipmunk_access.body_states and set_body_velocities for a fixed group of
 *     bodies (the creatures, the prey, the predators), reading and writing the same doubles.
 *
 * The chipmunk functions are pymunk's own (its cffi module is the chipmunk library): their
 * addresses are handed over once by world/chipmunk_access.py (bind()), so this module links
 * against nothing.  The struct layouts below are chipmunk 7's, as pymunk 7 declares them;
 * tests/test_world_compiled.py compares every result with the Python reference by float.hex.
 */

#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>

typedef struct {
    double x, y;
} cpVect;
typedef struct {
    uintptr_t group;
    unsigned int categories;
    unsigned int mask;
} cpShapeFilter;
typedef struct {
    void *shape;
    cpVect point;
    cpVect normal;
    double alpha;
} cpSegmentQueryInfo;
typedef struct {
    void *shape;
    cpVect point;
    double distance;
    cpVect gradient;
} cpPointQueryInfo;
typedef struct cpBody cpBody;
typedef struct cpSpace cpSpace;
typedef void (*cpBodyVelocityFunc)(cpBody *, cpVect, double, double);

static struct {
    int bound;
    double (*body_get_angle)(const cpBody *);
    cpVect (*body_get_position)(const cpBody *);
    cpVect (*body_get_velocity)(const cpBody *);
    double (*body_get_angular_velocity)(const cpBody *);
    void (*body_set_velocity)(cpBody *, cpVect);
    void (*body_set_angular_velocity)(cpBody *, double);
    void (*body_set_velocity_update_func)(cpBody *, cpBodyVelocityFunc);
    void (*body_update_velocity)(cpBody *, cpVect, double, double);
    void *(*space_segment_query_first)(cpSpace *, cpVect, cpVect, double, cpShapeFilter, cpSegmentQueryInfo *);
    void *(*space_point_query_nearest)(cpSpace *, cpVect, double, cpShapeFilter, cpPointQueryInfo *);
} cp;

static void *
as_pointer(PyObject *address)
{
    void *p = PyLong_AsVoidPtr(address);
    if (p == NULL && !PyErr_Occurred())
        PyErr_SetString(PyExc_ValueError, "a chipmunk address is NULL");
    return p;
}

/* bind(addresses): the chipmunk functions' addresses, in the order of chipmunk_access.BOUND_FUNCTIONS. */
static PyObject *
bind(PyObject *module, PyObject *addresses)
{
    void **slots[] = {
        (void **)&cp.body_get_angle,
        (void **)&cp.body_get_position,
        (void **)&cp.body_get_velocity,
        (void **)&cp.body_get_angular_velocity,
        (void **)&cp.body_set_velocity,
        (void **)&cp.body_set_angular_velocity,
        (void **)&cp.body_set_velocity_update_func,
        (void **)&cp.body_update_velocity,
        (void **)&cp.space_segment_query_first,
        (void **)&cp.space_point_query_nearest,
    };
    Py_ssize_t n = sizeof slots / sizeof slots[0];
    if (!PyTuple_Check(addresses) || PyTuple_GET_SIZE(addresses) != n) {
        PyErr_Format(PyExc_TypeError, "bind() takes a tuple of %zd addresses", n);
        return NULL;
    }
    for (Py_ssize_t i = 0; i < n; i++) {
        void *p = as_pointer(PyTuple_GET_ITEM(addresses, i));
        if (p == NULL)
            return NULL;
        *slots[i] = p;
    }
    cp.bound = 1;
    Py_RETURN_NONE;
}

static int
require_bound(void)
{
    if (!cp.bound) {
        PyErr_SetString(PyExc_RuntimeError, "world._chipmunk_calls.bind() was not called");
        return -1;
    }
    return 0;
}

/* ------------------------------------------------------------------ the robot's velocity update */

typedef struct RobotDrive {
    PyObject_HEAD
    PyObject *body_object; /* the pymunk.Body: keeps the cpBody alive while installed */
    cpBody *body;
    double linear_damping;  /* c [1/s] */
    double angular_damping; /* k [1/s] */
    double mass;            /* [kg] */
    double moment;          /* [kg m^2] */
    double force;           /* [N] the held command, clipped */
    double torque;          /* [N m] */
    double decay_dt;        /* [s] the substep the factors below are for; NaN: none yet */
    double linear_decay, linear_gain, angular_decay, angular_gain;
    struct RobotDrive *next; /* the installed drives: chipmunk's callback finds its own by body */
} RobotDrive;

static RobotDrive *installed = NULL;
/* pymunk's cffi calls cpSpaceStep with the GIL released, so a drive can be looked up in one
 * thread while another thread's World installs or drops its own: the list has its own lock. */
static PyThread_type_lock installed_lock = NULL;

static void
robot_velocity(cpBody *body, cpVect gravity, double damping, double dt)
{
    PyThread_acquire_lock(installed_lock, WAIT_LOCK);
    RobotDrive *d = installed;
    while (d != NULL && d->body != body)
        d = d->next;
    PyThread_release_lock(installed_lock);
    if (d == NULL) { /* cannot happen: a drive uninstalls itself before it goes */
        cp.body_update_velocity(body, gravity, damping, dt);
        return;
    }
    if (dt != d->decay_dt) {
        double c = d->linear_damping, k = d->angular_damping;
        d->linear_decay = exp(-c * dt);
        d->linear_gain = (1.0 - d->linear_decay) / (c * d->mass);
        d->angular_decay = exp(-k * dt);
        d->angular_gain = (1.0 - d->angular_decay) / (k * d->moment);
        d->decay_dt = dt;
    }
    double heading = cp.body_get_angle(body);
    cpVect v = cp.body_get_velocity(body);
    double omega = cp.body_get_angular_velocity(body);
    double decay = d->linear_decay, push = d->linear_gain * d->force;
    cpVect next = {v.x * decay + push * cos(heading), v.y * decay + push * sin(heading)};
    cp.body_set_velocity(body, next);
    cp.body_set_angular_velocity(body, omega * d->angular_decay + d->angular_gain * d->torque);
}

static void
drive_dealloc(PyObject *self)
{
    RobotDrive *d = (RobotDrive *)self;
    PyThread_acquire_lock(installed_lock, WAIT_LOCK);
    RobotDrive **link = &installed;
    while (*link != NULL && *link != d)
        link = &(*link)->next;
    int found = *link == d;
    if (found)
        *link = d->next;
    PyThread_release_lock(installed_lock);
    if (found) /* the body is still alive: this drive holds it */
        cp.body_set_velocity_update_func(d->body, cp.body_update_velocity);
    Py_XDECREF(d->body_object);
    PyObject_Free(self);
}

static PyObject *
drive_set_motor(PyObject *self, PyObject *const *args, Py_ssize_t nargs)
{
    RobotDrive *d = (RobotDrive *)self;
    if (nargs != 2) {
        PyErr_SetString(PyExc_TypeError, "set_motor(force, torque)");
        return NULL;
    }
    double force = PyFloat_AsDouble(args[0]);
    if (force == -1.0 && PyErr_Occurred())
        return NULL;
    double torque = PyFloat_AsDouble(args[1]);
    if (torque == -1.0 && PyErr_Occurred())
        return NULL;
    d->force = force;
    d->torque = torque;
    Py_RETURN_NONE;
}

static PyMethodDef drive_methods[] = {
    {"set_motor", (PyCFunction)(void (*)(void))drive_set_motor, METH_FASTCALL,
     "set_motor(force, torque): the held command [N], [N m], already clipped"},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject RobotDriveType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "world._chipmunk_calls.RobotDrive",
    .tp_doc = "The robot's compiled velocity update, installed on its chipmunk body while this object lives.",
    .tp_basicsize = sizeof(RobotDrive),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_dealloc = drive_dealloc,
    .tp_methods = drive_methods,
};

/* drive(body, body_address, linear_damping, angular_damping, mass, moment) -> RobotDrive */
static PyObject *
drive(PyObject *module, PyObject *args)
{
    PyObject *body_object, *address;
    double c, k, mass, moment;
    if (!PyArg_ParseTuple(args, "OOdddd:drive", &body_object, &address, &c, &k, &mass, &moment))
        return NULL;
    if (require_bound() < 0)
        return NULL;
    cpBody *body = as_pointer(address);
    if (body == NULL)
        return NULL;
    PyThread_acquire_lock(installed_lock, WAIT_LOCK);
    int taken = 0;
    for (RobotDrive *other = installed; other != NULL; other = other->next)
        taken |= other->body == body;
    PyThread_release_lock(installed_lock);
    if (taken) {
        PyErr_SetString(PyExc_ValueError, "this body already has a drive");
        return NULL;
    }
    RobotDrive *d = PyObject_New(RobotDrive, &RobotDriveType);
    if (d == NULL)
        return NULL;
    Py_INCREF(body_object);
    d->body_object = body_object;
    d->body = body;
    d->linear_damping = c;
    d->angular_damping = k;
    d->mass = mass;
    d->moment = moment;
    d->force = 0.0;
    d->torque = 0.0;
    d->decay_dt = NAN;
    d->linear_decay = d->linear_gain = d->angular_decay = d->angular_gain = NAN;
    PyThread_acquire_lock(installed_lock, WAIT_LOCK);
    d->next = installed;
    installed = d;
    PyThread_release_lock(installed_lock);
    cp.body_set_velocity_update_func(body, robot_velocity);
    return (PyObject *)d;
}

/* ------------------------------------------------------------------ the rays */

#define MAX_RAYS 256

typedef struct {
    PyObject_HEAD
    PyObject *space_object; /* the pymunk.Space: keeps the cpSpace alive */
    cpSpace *space;
    cpBody *body;           /* the robot's (its World keeps the body alive as long as this caster) */
    cpShapeFilter filter;
    double reach;           /* [m] robot_radius + ray_range, from the centre */
    double radius;          /* [m] robot_radius */
    double ray_range;       /* [m] */
    double clear_margin;    /* [m] */
    PyObject *clear;        /* the readings in the open: (ray_range,) * n */
    int n;
    double dx[MAX_RAYS], dy[MAX_RAYS]; /* unit directions in the robot frame */
} RayCaster;

static void
caster_dealloc(PyObject *self)
{
    RayCaster *r = (RayCaster *)self;
    Py_XDECREF(r->space_object);
    Py_XDECREF(r->clear);
    PyObject_Free(self);
}

/* distances() -> the rim-to-wall distances [m] of every ray, as World.ray_distances computes them */
static PyObject *
caster_distances(PyObject *self, PyObject *unused)
{
    RayCaster *r = (RayCaster *)self;
    cpVect start = cp.body_get_position(r->body);
    double angle = cp.body_get_angle(r->body);
    double cos_h = cos(angle), sin_h = sin(angle);
    double reach = r->reach;
    cpPointQueryInfo point_info;
    if (cp.space_point_query_nearest(r->space, start, reach + r->clear_margin, r->filter, &point_info) == NULL) {
        Py_INCREF(r->clear);
        return r->clear;
    }
    PyObject *distances = PyTuple_New(r->n);
    if (distances == NULL)
        return NULL;
    cpSegmentQueryInfo info;
    for (int i = 0; i < r->n; i++) {
        double dx = r->dx[i], dy = r->dy[i];
        cpVect end = {start.x + reach * (cos_h * dx - sin_h * dy), start.y + reach * (sin_h * dx + cos_h * dy)};
        double distance;
        if (cp.space_segment_query_first(r->space, start, end, 0.0, r->filter, &info) != NULL) {
            distance = info.alpha * reach - r->radius;
            distance = distance > 0.0 ? distance : 0.0;
        }
        else
            distance = r->ray_range;
        PyObject *value = PyFloat_FromDouble(distance);
        if (value == NULL) {
            Py_DECREF(distances);
            return NULL;
        }
        PyTuple_SET_ITEM(distances, i, value);
    }
    return distances;
}

static PyMethodDef caster_methods[] = {
    {"distances", caster_distances, METH_NOARGS, "distances() -> tuple of the rays' rim-to-wall distances [m]"},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject RayCasterType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "world._chipmunk_calls.RayCaster",
    .tp_doc = "World.ray_distances compiled: one robot's rays through one space.",
    .tp_basicsize = sizeof(RayCaster),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_dealloc = caster_dealloc,
    .tp_methods = caster_methods,
};

/* rays(space, space_address, body_address, (group, categories, mask), directions, reach, radius,
 *      ray_range, clear_margin, clear) -> RayCaster */
static PyObject *
rays(PyObject *module, PyObject *args)
{
    PyObject *space_object, *space_address, *body_address, *directions, *clear;
    unsigned long long group;
    unsigned int categories, mask;
    double reach, radius, ray_range, clear_margin;
    if (!PyArg_ParseTuple(args, "OOO(KII)O!ddddO!:rays", &space_object, &space_address, &body_address, &group,
                          &categories, &mask, &PyTuple_Type, &directions, &reach, &radius, &ray_range,
                          &clear_margin, &PyTuple_Type, &clear))
        return NULL;
    if (require_bound() < 0)
        return NULL;
    Py_ssize_t n = PyTuple_GET_SIZE(directions);
    if (n < 1 || n > MAX_RAYS || PyTuple_GET_SIZE(clear) != n) {
        PyErr_Format(PyExc_ValueError, "1 to %d ray directions, as many clear readings", MAX_RAYS);
        return NULL;
    }
    cpSpace *space = as_pointer(space_address);
    cpBody *body = space == NULL ? NULL : as_pointer(body_address);
    if (body == NULL)
        return NULL;
    RayCaster *r = PyObject_New(RayCaster, &RayCasterType);
    if (r == NULL)
        return NULL;
    r->space_object = NULL;
    r->clear = NULL;
    for (Py_ssize_t i = 0; i < n; i++) {
        PyObject *pair = PyTuple_GET_ITEM(directions, i);
        if (!PyArg_ParseTuple(pair, "dd:a ray direction", &r->dx[i], &r->dy[i])) {
            Py_DECREF(r);
            return NULL;
        }
    }
    Py_INCREF(space_object);
    r->space_object = space_object;
    Py_INCREF(clear);
    r->clear = clear;
    r->space = space;
    r->body = body;
    r->filter.group = (uintptr_t)group;
    r->filter.categories = categories;
    r->filter.mask = mask;
    r->reach = reach;
    r->radius = radius;
    r->ray_range = ray_range;
    r->clear_margin = clear_margin;
    r->n = (int)n;
    return (PyObject *)r;
}

/* ------------------------------------------------------------------ groups of bodies */

typedef struct {
    PyObject_HEAD
    PyObject *owners; /* the pymunk.Body objects: keep the cpBodies alive */
    Py_ssize_t n;
    cpBody *bodies[1]; /* n of them (a variable-size object) */
} BodyGroup;

static void
group_dealloc(PyObject *self)
{
    Py_XDECREF(((BodyGroup *)self)->owners);
    PyObject_Free(self);
}

/* states() -> ((x, y, vx, vy), ...) of every body, in order: chipmunk_access.body_states */
static PyObject *
group_states(PyObject *self, PyObject *unused)
{
    BodyGroup *g = (BodyGroup *)self;
    PyObject *states = PyTuple_New(g->n);
    if (states == NULL)
        return NULL;
    for (Py_ssize_t i = 0; i < g->n; i++) {
        cpVect p = cp.body_get_position(g->bodies[i]);
        cpVect v = cp.body_get_velocity(g->bodies[i]);
        PyObject *state = Py_BuildValue("(dddd)", p.x, p.y, v.x, v.y);
        if (state == NULL) {
            Py_DECREF(states);
            return NULL;
        }
        PyTuple_SET_ITEM(states, i, state);
    }
    return states;
}

/* set_velocities(velocities): (vx, vy) per body, pairwise: chipmunk_access.set_body_velocities */
static PyObject *
group_set_velocities(PyObject *self, PyObject *velocities)
{
    BodyGroup *g = (BodyGroup *)self;
    PyObject *seq = PySequence_Fast(velocities, "velocities are a sequence of (vx, vy) pairs");
    if (seq == NULL)
        return NULL;
    if (PySequence_Fast_GET_SIZE(seq) != g->n) {
        PyErr_Format(PyExc_ValueError, "%zd velocities for %zd bodies", PySequence_Fast_GET_SIZE(seq), g->n);
        Py_DECREF(seq);
        return NULL;
    }
    cpVect v[256];
    for (Py_ssize_t i = 0; i < g->n; i++) {
        if (!PyArg_ParseTuple(PySequence_Fast_GET_ITEM(seq, i), "dd:a velocity", &v[i].x, &v[i].y)) {
            Py_DECREF(seq);
            return NULL;
        }
    }
    Py_DECREF(seq);
    for (Py_ssize_t i = 0; i < g->n; i++) /* all checked first: nothing half-set */
        cp.body_set_velocity(g->bodies[i], v[i]);
    Py_RETURN_NONE;
}

static PyMethodDef group_methods[] = {
    {"states", group_states, METH_NOARGS, "states() -> ((x, y, vx, vy), ...) [m, m/s], world frame, in order"},
    {"set_velocities", group_set_velocities, METH_O, "set_velocities(velocities): (vx, vy) [m/s] per body"},
    {NULL, NULL, 0, NULL},
};

static PyTypeObject BodyGroupType = {
    PyVarObject_HEAD_INIT(NULL, 0)
    .tp_name = "world._chipmunk_calls.BodyGroup",
    .tp_doc = "Bodies read and set together: chipmunk_access.body_states and set_body_velocities, compiled.",
    .tp_basicsize = offsetof(BodyGroup, bodies),
    .tp_itemsize = sizeof(cpBody *),
    .tp_flags = Py_TPFLAGS_DEFAULT,
    .tp_dealloc = group_dealloc,
    .tp_methods = group_methods,
};

/* bodies(owners, addresses) -> BodyGroup */
static PyObject *
bodies(PyObject *module, PyObject *args)
{
    PyObject *owners, *addresses;
    if (!PyArg_ParseTuple(args, "O!O!:bodies", &PyTuple_Type, &owners, &PyTuple_Type, &addresses))
        return NULL;
    if (require_bound() < 0)
        return NULL;
    Py_ssize_t n = PyTuple_GET_SIZE(addresses);
    if (n > 256 || PyTuple_GET_SIZE(owners) != n) {
        PyErr_SetString(PyExc_ValueError, "at most 256 bodies, one owner per address");
        return NULL;
    }
    BodyGroup *g = PyObject_NewVar(BodyGroup, &BodyGroupType, n);
    if (g == NULL)
        return NULL;
    g->owners = NULL;
    g->n = n;
    for (Py_ssize_t i = 0; i < n; i++) {
        g->bodies[i] = as_pointer(PyTuple_GET_ITEM(addresses, i));
        if (g->bodies[i] == NULL) {
            Py_DECREF(g);
            return NULL;
        }
    }
    Py_INCREF(owners);
    g->owners = owners;
    return (PyObject *)g;
}

static PyMethodDef methods[] = {
    {"bodies", bodies, METH_VARARGS, "bodies(owners, addresses) -> BodyGroup"},
    {"bind", bind, METH_O, "bind(addresses): the chipmunk functions to call, once per process"},
    {"drive", drive, METH_VARARGS,
     "drive(body, body_address, linear_damping, angular_damping, mass, moment) -> RobotDrive"},
    {"rays", rays, METH_VARARGS,
     "rays(space, space_address, body_address, filter, directions, reach, radius, ray_range, clear_margin, clear)"
     " -> RayCaster"},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module_def = {
    PyModuleDef_HEAD_INIT,
    .m_name = "world._chipmunk_calls",
    .m_doc = "The world's per-tick chipmunk calls, compiled (bitwise the results of world/world.py's Python).",
    .m_size = -1,
    .m_methods = methods,
};

PyMODINIT_FUNC
PyInit__chipmunk_calls(void)
{
    if (PyType_Ready(&RobotDriveType) < 0 || PyType_Ready(&RayCasterType) < 0 || PyType_Ready(&BodyGroupType) < 0)
        return NULL;
    if (installed_lock == NULL && (installed_lock = PyThread_allocate_lock()) == NULL) {
        PyErr_NoMemory();
        return NULL;
    }
    return PyModule_Create(&module_def);
}
