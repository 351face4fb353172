/* The FMU's binary: FMI 2.0 and FMI 3.0 co-simulation entry points that run the pythonfmu /
 * pythonfmu3 slave class in the process's Python (clutch_damper_ros, doc/fmu.md).  One library
 * serves both: the FMI 2.0 FMU calls its fmi2* functions, the FMI 3.0 FMU its fmi3* ones.
 *
 * Written for this project in place of pythonfmu 0.7.0's and pythonfmu3 0.3.4's prebuilt
 * wrappers, which release their interpreter holder twice at process exit (a static
 * std::shared_ptr destroyed by the static destructors, then reset by the library's unload
 * hook): glibc aborted the host at exit in most runs ("corrupted double-linked list", exit 134).
 * Here nothing Python-related is freed at exit, and every reference is owned by exactly one place:
 *
 * - the interpreter: the host's own when it is Python (fmpy, libcosimpy, a script); otherwise
 *   started at the first instantiation and kept until the process ends (never finalised: a
 *   host may unload the library while numba's and LLVM's state lives in that interpreter);
 * - an instance: the slave object and its class, released when the instance is freed only;
 * - strings handed to the host by a string getter: kept until the next call of that instance.
 *
 * The slave is pythonfmu's Python class (Fmi2Slave) or pythonfmu3's (Fmi3Slave): its get_real /
 * get_float64 / set_... / do_step / ... methods and its log queue.  FMU state and its
 * serialisation are not provided (the model descriptions say so), nor directional derivatives,
 * nor FMI 3.0's event mode, clocks, binaries and the integer types other than Int32.
 *
 * The FMI types are declared here as the standards define them (FMI 2.0.x section 2.1, FMI 3.0
 * section 2.2). */

#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void* fmi2Component;
typedef void* fmi2ComponentEnvironment;
typedef void* fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char* fmi2String;
typedef char fmi2Byte;

typedef enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending } fmi2Status;
typedef enum { fmi2ModelExchange, fmi2CoSimulation } fmi2Type;
typedef enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated } fmi2StatusKind;

typedef void (*fmi2CallbackLogger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String, ...);
typedef void* (*fmi2CallbackAllocateMemory)(size_t, size_t);
typedef void (*fmi2CallbackFreeMemory)(void*);
typedef void (*fmi2StepFinished)(fmi2ComponentEnvironment, fmi2Status);

typedef struct {
    const fmi2CallbackLogger logger;
    const fmi2CallbackAllocateMemory allocateMemory;
    const fmi2CallbackFreeMemory freeMemory;
    const fmi2StepFinished stepFinished;
    const fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

#define EXPORT __attribute__((visibility("default")))

/* FMI 3.0's logger (declared here: the Instance holds either) */
typedef void* fmi3InstanceEnvironment;
typedef void (*fmi3LogMessageCallback)(fmi3InstanceEnvironment, int, const char*, const char*);

typedef struct {
    PyObject* slave;      /* owned */
    PyObject* strings;    /* owned list: the last fmi2GetString's bytes */
    char* name;
    char* resources;
    char* token;          /* the GUID (FMI 2.0) or instantiation token (FMI 3.0) the host passed */
    int visible;
    int logging;
    int fatal;            /* after a fatal status only fmi2FreeInstance is served */
    int state;            /* where the instance is in the co-simulation state machine (ST_*) */
    int terminated_by_slave;
    double last_successful_time;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
    int fmi3;                       /* an FMI 3.0 instance: logs through logger3 */
    fmi3LogMessageCallback logger3;
} Instance;

/* The co-simulation state machine (FMI 2.0 section 4.2.4, FMI 3.0 section 4.2.1): a call outside
 * the states that allow it is the host's mistake, answered with Error (not Fatal: the model's
 * computations are fine, and reset and free still work), after which the instance is in the
 * error state: get calls, reset and free only. */
enum { ST_INSTANTIATED = 1, ST_INITIALIZATION = 2, ST_STEP = 4, ST_TERMINATED = 8, ST_ERROR = 16 };
#define ST_GET (ST_INITIALIZATION | ST_STEP | ST_TERMINATED | ST_ERROR)
#define ST_SET (ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP)

static const char* state_name(int state)
{
    switch (state) {
        case ST_INSTANTIATED: return "instantiated";
        case ST_INITIALIZATION: return "initialization mode";
        case ST_STEP: return "step mode";
        case ST_TERMINATED: return "terminated";
        default: return "error";
    }
}

/* ---------------------------------------------------------------------------------------------- */

static void host_log(Instance* inst, fmi2Status status, const char* category, const char* message)
{
    if (!(inst->logging || status >= fmi2Warning)) return;
    if (inst->fmi3) {
        if (inst->logger3 != NULL) inst->logger3(inst->environment, (int)status, category, message);
    } else if (inst->logger != NULL) {
        inst->logger(inst->environment, inst->name, status, category, "%s", message);
    }
}

static const char* category_of(fmi2Status status)
{
    switch (status) {
        case fmi2Warning: return "logStatusWarning";
        case fmi2Discard: return "logStatusDiscard";
        case fmi2Error: return "logStatusError";
        case fmi2Fatal: return "logStatusFatal";
        default: return "logAll";
    }
}

/* The slave's queued log messages to the host (the GIL held). */
static void drain_log(Instance* inst)
{
    if (inst->slave == NULL) return;
    PyObject* queue = PyObject_GetAttrString(inst->slave, "log_queue");
    if (queue == NULL) {
        PyErr_Clear();
        return;
    }
    if (PyList_Check(queue)) {
        Py_ssize_t n = PyList_Size(queue);
        for (Py_ssize_t i = 0; i < n; i++) {
            PyObject* item = PyList_GetItem(queue, i); /* borrowed */
            PyObject* msg = PyObject_GetAttrString(item, "msg");
            PyObject* category = PyObject_GetAttrString(item, "category");
            PyObject* status = PyObject_GetAttrString(item, "status");
            long level = status != NULL ? PyLong_AsLong(status) : 0;
            const char* text = msg != NULL ? PyUnicode_AsUTF8(msg) : NULL;
            const char* cat = (category != NULL && PyUnicode_Check(category)) ? PyUnicode_AsUTF8(category) : NULL;
            if (PyErr_Occurred()) PyErr_Clear();
            if (text != NULL) host_log(inst, (fmi2Status)level, cat != NULL ? cat : category_of((fmi2Status)level), text);
            Py_XDECREF(msg);
            Py_XDECREF(category);
            Py_XDECREF(status);
        }
        PyList_SetSlice(queue, 0, n, NULL);
    }
    Py_DECREF(queue);
}

/* After a call into Python (the GIL held): fmi2OK, or the pending exception reported as Error
 * (the instance then in the error state: the host may still reset or free it). */
static fmi2Status finish(Instance* inst, PyObject* result, const char* what)
{
    if (result != NULL) {
        Py_DECREF(result);
        drain_log(inst);
        return fmi2OK;
    }
    PyObject *type, *value, *traceback;
    PyErr_Fetch(&type, &value, &traceback);
    PyErr_NormalizeException(&type, &value, &traceback);
    PyObject* text = value != NULL ? PyObject_Str(value) : NULL;
    const char* utf8 = text != NULL ? PyUnicode_AsUTF8(text) : NULL;
    const char* kind = type != NULL ? ((PyTypeObject*)type)->tp_name : "error";
    char message[2048];
    snprintf(message, sizeof message, "%s: %s: %s", what, kind, utf8 != NULL ? utf8 : "unknown Python error");
    if (PyErr_Occurred()) PyErr_Clear();
    Py_XDECREF(text);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(traceback);
    drain_log(inst);
    host_log(inst, fmi2Error, "logStatusError", message);
    inst->state = ST_ERROR;
    return fmi2Error;
}

/* The host's mistake, said in the log: Error, and the instance in the error state. */
static fmi2Status refuse(Instance* inst, const char* what, const char* why)
{
    char message[1024];
    snprintf(message, sizeof message, "%s: %s", what, why);
    host_log(inst, fmi2Error, "logStatusError", message);
    inst->state = ST_ERROR;
    return fmi2Error;
}

static fmi2Status out_of_order(Instance* inst, const char* what)
{
    char why[256];
    snprintf(why, sizeof why, "not allowed in the state '%s' (the co-simulation state machine)", state_name(inst->state));
    return refuse(inst, what, why);
}

static int ensure_python(void)
{
    if (!Py_IsInitialized()) {
        Py_InitializeEx(0);
        if (!Py_IsInitialized()) return 0;
        PyEval_SaveThread(); /* the GIL is taken per call, from whichever thread calls */
    }
    return 1;
}

static char* copy_string(const char* text)
{
    size_t n = strlen(text) + 1;
    char* out = malloc(n);
    if (out != NULL) memcpy(out, text, n);
    return out;
}

/* file:///a/b%20c/resources -> /a/b c/resources */
static char* resource_path(const char* uri)
{
    const char* path = uri;
    if (strncmp(path, "file://", 7) == 0) path += 7;
    else if (strncmp(path, "file:", 5) == 0) path += 5;
    if (strncmp(path, "localhost/", 10) == 0) path += 9;
    char* out = malloc(strlen(path) + 1);
    if (out == NULL) return NULL;
    size_t j = 0;
    for (size_t i = 0; path[i] != '\0'; i++) {
        if (path[i] == '%' && path[i + 1] != '\0' && path[i + 2] != '\0') {
            char hex[3] = {path[i + 1], path[i + 2], '\0'};
            out[j++] = (char)strtol(hex, NULL, 16);
            i += 2;
        } else {
            out[j++] = path[i];
        }
    }
    out[j] = '\0';
    size_t n = strlen(out);
    while (n > 1 && out[n - 1] == '/') out[--n] = '\0';
    return out;
}

/* The slave object: clutch_damper_ros.fmu.bridge.instantiate(resources, name, visible, version, token). */
static PyObject* create_slave(Instance* inst)
{
    PyObject* bridge = PyImport_ImportModule("clutch_damper_ros.fmu.bridge");
    if (bridge == NULL) return NULL;
    PyObject* slave = PyObject_CallMethod(bridge, "instantiate", "ssiis", inst->resources, inst->name, inst->visible,
                                          inst->fmi3 ? 3 : 2, inst->token);
    Py_DECREF(bridge);
    return slave;
}

static void free_instance(Instance* inst)
{
    free(inst->name);
    free(inst->resources);
    free(inst->token);
    free(inst);
}

/* ---------------------------------------------------------------------------------------------- */

EXPORT const char* fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char* fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                                      const fmi2String categories[])
{
    (void)nCategories;
    (void)categories;
    if (c == NULL) return fmi2Error;
    ((Instance*)c)->logging = loggingOn != 0;
    return fmi2OK;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    fmi2CallbackLogger logger = functions != NULL ? functions->logger : NULL;
    fmi2ComponentEnvironment environment = functions != NULL ? functions->componentEnvironment : NULL;
    const char* name = instanceName != NULL ? instanceName : "";
    if (fmuType != fmi2CoSimulation) {
        if (logger != NULL) logger(environment, name, fmi2Error, "logStatusError", "%s", "only co-simulation is provided");
        return NULL;
    }
    if (fmuResourceLocation == NULL || !ensure_python()) {
        if (logger != NULL) logger(environment, name, fmi2Error, "logStatusError", "%s", "no resource location, or no Python");
        return NULL;
    }
    Instance* inst = calloc(1, sizeof(Instance));
    if (inst == NULL) return NULL;
    inst->name = copy_string(name);
    inst->resources = resource_path(fmuResourceLocation);
    inst->token = copy_string(fmuGUID != NULL ? fmuGUID : "");
    inst->visible = visible != 0;
    inst->logging = loggingOn != 0;
    inst->logger = logger;
    inst->environment = environment;
    inst->state = ST_INSTANTIATED;
    if (inst->name == NULL || inst->resources == NULL || inst->token == NULL) {
        free_instance(inst);
        return NULL;
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    inst->slave = create_slave(inst);
    fmi2Status status = inst->slave != NULL ? fmi2OK : finish(inst, NULL, "fmi2Instantiate");
    if (status == fmi2OK) {
        inst->strings = PyList_New(0);
        drain_log(inst);
    }
    PyGILState_Release(gil);
    if (status != fmi2OK || inst->strings == NULL) {
        if (inst->slave != NULL || inst->strings != NULL) {
            gil = PyGILState_Ensure();
            Py_CLEAR(inst->slave);
            Py_CLEAR(inst->strings);
            PyGILState_Release(gil);
        }
        free_instance(inst);
        return NULL;
    }
    return inst;
}

EXPORT void fmi2FreeInstance(fmi2Component c)
{
    Instance* inst = (Instance*)c;
    if (inst == NULL) return;
    PyGILState_STATE gil = PyGILState_Ensure();
    drain_log(inst);
    Py_CLEAR(inst->slave);
    Py_CLEAR(inst->strings);
    PyGILState_Release(gil);
    free_instance(inst);
}

#define SERVED(inst, states, what)                                                                 \
    do {                                                                                           \
        if ((inst) == NULL) return fmi2Error;                                                      \
        if ((inst)->fatal) return fmi2Fatal;                                                       \
        if (!((inst)->state & (states))) return out_of_order((inst), (what));                      \
    } while (0)

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance* inst = (Instance*)c;
    SERVED(inst, ST_INSTANTIATED, "fmi2SetupExperiment");
    inst->last_successful_time = startTime;
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject* stop = stopTimeDefined ? PyFloat_FromDouble(stopTime) : (Py_INCREF(Py_None), Py_None);
    PyObject* tol = toleranceDefined ? PyFloat_FromDouble(tolerance) : (Py_INCREF(Py_None), Py_None);
    PyObject* result = PyObject_CallMethod(inst->slave, "setup_experiment", "dOO", startTime, stop, tol);
    Py_DECREF(stop);
    Py_DECREF(tol);
    fmi2Status status = finish(inst, result, "fmi2SetupExperiment");
    PyGILState_Release(gil);
    return status;
}

/* slave.<method>() in one of ``states``; the instance in ``next`` after it. */
static fmi2Status call_no_args(Instance* inst, const char* method, const char* what, int states, int next)
{
    SERVED(inst, states, what);
    PyGILState_STATE gil = PyGILState_Ensure();
    fmi2Status status = finish(inst, PyObject_CallMethod(inst->slave, method, NULL), what);
    PyGILState_Release(gil);
    if (status == fmi2OK) inst->state = next;
    return status;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return call_no_args((Instance*)c, "enter_initialization_mode", "fmi2EnterInitializationMode", ST_INSTANTIATED,
                        ST_INITIALIZATION);
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return call_no_args((Instance*)c, "exit_initialization_mode", "fmi2ExitInitializationMode", ST_INITIALIZATION,
                        ST_STEP);
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    return call_no_args((Instance*)c, "terminate", "fmi2Terminate", ST_STEP, ST_TERMINATED);
}

/* A new slave object in place of the old: the state right after fmi2Instantiate. */
EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    Instance* inst = (Instance*)c;
    SERVED(inst, ST_INSTANTIATED | ST_INITIALIZATION | ST_STEP | ST_TERMINATED | ST_ERROR, "fmi2Reset");
    PyGILState_STATE gil = PyGILState_Ensure();
    drain_log(inst);
    PyObject* fresh = create_slave(inst);
    fmi2Status status = fmi2OK;
    if (fresh == NULL) {
        status = finish(inst, NULL, "fmi2Reset");
    } else {
        Py_SETREF(inst->slave, fresh);
        inst->terminated_by_slave = 0;
        inst->state = ST_INSTANTIATED;
        inst->last_successful_time = 0.0;
        drain_log(inst);
    }
    PyGILState_Release(gil);
    return status;
}

static PyObject* references(const fmi2ValueReference vr[], size_t nvr)
{
    PyObject* list = PyList_New((Py_ssize_t)nvr);
    if (list == NULL) return NULL;
    for (size_t i = 0; i < nvr; i++) {
        PyObject* item = PyLong_FromUnsignedLong(vr[i]);
        if (item == NULL) {
            Py_DECREF(list);
            return NULL;
        }
        PyList_SET_ITEM(list, (Py_ssize_t)i, item); /* steals */
    }
    return list;
}

/* values = slave.<method>(vrs); each converted by `convert` into out[i]. */
static fmi2Status get_values(Instance* inst, const char* method, const char* what, const fmi2ValueReference vr[],
                             size_t nvr, void (*convert)(PyObject*, void*, size_t), void* out)
{
    SERVED(inst, ST_GET, what);
    if (nvr > 0 && (vr == NULL || out == NULL)) return refuse(inst, what, "a NULL array");
    if (nvr == 0) return fmi2OK;
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject* vrs = references(vr, nvr);
    PyObject* values = vrs != NULL ? PyObject_CallMethod(inst->slave, method, "O", vrs) : NULL;
    Py_XDECREF(vrs);
    PyObject* seq = values != NULL ? PySequence_Fast(values, "the slave's values are not a sequence") : NULL;
    Py_XDECREF(values);
    if (seq != NULL && (size_t)PySequence_Fast_GET_SIZE(seq) != nvr) {
        PyErr_Format(PyExc_ValueError, "%zd values for %zu references", PySequence_Fast_GET_SIZE(seq), nvr);
        Py_CLEAR(seq);
    }
    if (seq != NULL) {
        for (size_t i = 0; i < nvr && !PyErr_Occurred(); i++) convert(PySequence_Fast_GET_ITEM(seq, i), out, i);
        if (PyErr_Occurred()) Py_CLEAR(seq);
    }
    fmi2Status status = finish(inst, seq, what); /* releases seq */
    PyGILState_Release(gil);
    return status;
}

static void to_real(PyObject* item, void* out, size_t i) { ((fmi2Real*)out)[i] = PyFloat_AsDouble(item); }
static void to_integer(PyObject* item, void* out, size_t i) { ((fmi2Integer*)out)[i] = (fmi2Integer)PyLong_AsLong(item); }
static void to_boolean(PyObject* item, void* out, size_t i)
{
    int truth = PyObject_IsTrue(item);
    ((fmi2Boolean*)out)[i] = truth > 0;
}

typedef struct {
    Instance* inst;
    fmi2String* out;
} StringTarget;

static void to_string(PyObject* item, void* target, size_t i)
{
    StringTarget* t = (StringTarget*)target;
    PyObject* bytes = PyUnicode_AsUTF8String(item);
    if (bytes == NULL) return;
    if (PyList_Append(t->inst->strings, bytes) == 0) t->out[i] = PyBytes_AS_STRING(bytes);
    Py_DECREF(bytes); /* the list keeps it until the next fmi2GetString */
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[])
{
    return get_values((Instance*)c, "get_real", "fmi2GetReal", vr, nvr, to_real, value);
}

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[])
{
    return get_values((Instance*)c, "get_integer", "fmi2GetInteger", vr, nvr, to_integer, value);
}

EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[])
{
    return get_values((Instance*)c, "get_boolean", "fmi2GetBoolean", vr, nvr, to_boolean, value);
}

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[])
{
    Instance* inst = (Instance*)c;
    SERVED(inst, ST_GET, "fmi2GetString");
    PyGILState_STATE gil = PyGILState_Ensure();
    PyList_SetSlice(inst->strings, 0, PyList_GET_SIZE(inst->strings), NULL); /* the last call's strings */
    PyGILState_Release(gil);
    StringTarget target = {inst, value};
    return get_values(inst, "get_string", "fmi2GetString", vr, nvr, to_string, &target);
}

/* slave.<method>(vrs, values), values made by `make`. */
static fmi2Status set_values(Instance* inst, const char* method, const char* what, const fmi2ValueReference vr[],
                             size_t nvr, PyObject* (*make)(const void*, size_t), const void* in)
{
    SERVED(inst, ST_SET, what);
    if (nvr > 0 && (vr == NULL || in == NULL)) return refuse(inst, what, "a NULL array");
    if (nvr == 0) return fmi2OK;
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject* vrs = references(vr, nvr);
    PyObject* values = PyList_New((Py_ssize_t)nvr);
    for (size_t i = 0; values != NULL && i < nvr; i++) {
        PyObject* item = make(in, i);
        if (item == NULL) {
            Py_CLEAR(values);
            break;
        }
        PyList_SET_ITEM(values, (Py_ssize_t)i, item);
    }
    PyObject* result = (vrs != NULL && values != NULL) ? PyObject_CallMethod(inst->slave, method, "OO", vrs, values) : NULL;
    Py_XDECREF(vrs);
    Py_XDECREF(values);
    fmi2Status status = finish(inst, result, what);
    PyGILState_Release(gil);
    return status;
}

static PyObject* from_real(const void* in, size_t i) { return PyFloat_FromDouble(((const fmi2Real*)in)[i]); }
static PyObject* from_integer(const void* in, size_t i) { return PyLong_FromLong(((const fmi2Integer*)in)[i]); }
static PyObject* from_boolean(const void* in, size_t i) { return PyBool_FromLong(((const fmi2Boolean*)in)[i] != 0); }
static PyObject* from_string(const void* in, size_t i)
{
    const char* text = ((const fmi2String*)in)[i];
    return PyUnicode_FromString(text != NULL ? text : "");
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[])
{
    return set_values((Instance*)c, "set_real", "fmi2SetReal", vr, nvr, from_real, value);
}

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Integer value[])
{
    return set_values((Instance*)c, "set_integer", "fmi2SetInteger", vr, nvr, from_integer, value);
}

EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Boolean value[])
{
    return set_values((Instance*)c, "set_boolean", "fmi2SetBoolean", vr, nvr, from_boolean, value);
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[])
{
    return set_values((Instance*)c, "set_string", "fmi2SetString", vr, nvr, from_string, value);
}

/* A step from where the instance is, of a finite positive size (else refused, saying which). */
static int step_is_sound(Instance* inst, const char* what, double current, double step)
{
    char why[256];
    if (!isfinite(step) || !(step > 0.0)) {
        snprintf(why, sizeof why, "communication step size %g s: must be a finite number > 0", step);
        refuse(inst, what, why);
        return 0;
    }
    double at = inst->last_successful_time;
    if (!isfinite(current) || fabs(current - at) > 1e-9 * fmax(1.0, fabs(at))) {
        snprintf(why, sizeof why, "current communication point %.9g s, but the FMU is at %.9g s: time may neither "
                 "go back nor jump ahead", current, at);
        refuse(inst, what, why);
        return 0;
    }
    return 1;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance* inst = (Instance*)c;
    SERVED(inst, ST_STEP, "fmi2DoStep");
    if (!step_is_sound(inst, "fmi2DoStep", currentCommunicationPoint, communicationStepSize)) return fmi2Error;
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject* result = PyObject_CallMethod(inst->slave, "do_step", "dd", currentCommunicationPoint, communicationStepSize);
    int accepted = result != NULL ? PyObject_IsTrue(result) : 0;
    if (accepted < 0) accepted = 0;
    fmi2Status status = finish(inst, result, "fmi2DoStep");
    PyGILState_Release(gil);
    if (status != fmi2OK) return status;
    if (!accepted) { /* the slave declined the step: it wants to stop here */
        inst->terminated_by_slave = 1;
        return fmi2Discard;
    }
    inst->last_successful_time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c)
{
    (void)c;
    return fmi2Error; /* steps are synchronous */
}

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status* value)
{
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real* value)
{
    Instance* inst = (Instance*)c;
    if (inst == NULL || s != fmi2LastSuccessfulTime) return fmi2Discard;
    *value = inst->last_successful_time;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer* value)
{
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean* value)
{
    Instance* inst = (Instance*)c;
    if (inst == NULL || s != fmi2Terminated) return fmi2Discard;
    *value = inst->terminated_by_slave;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String* value)
{
    (void)c;
    (void)s;
    (void)value;
    return fmi2Discard;
}

/* Not provided (the model description says canGetAndSetFMUstate, canSerializeFMUstate false and
 * gives no derivatives): each says so and returns fmi2Error. */
static fmi2Status not_provided(fmi2Component c, const char* what)
{
    Instance* inst = (Instance*)c;
    if (inst != NULL) host_log(inst, fmi2Error, "logStatusError", what);
    return fmi2Error;
}

EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate* s)
{
    (void)s;
    return not_provided(c, "fmi2GetFMUstate: not provided");
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s)
{
    (void)s;
    return not_provided(c, "fmi2SetFMUstate: not provided");
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate* s)
{
    (void)s;
    return not_provided(c, "fmi2FreeFMUstate: not provided");
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t* size)
{
    (void)s;
    (void)size;
    return not_provided(c, "fmi2SerializedFMUstateSize: not provided");
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte bytes[], size_t size)
{
    (void)s;
    (void)bytes;
    (void)size;
    return not_provided(c, "fmi2SerializeFMUstate: not provided");
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte bytes[], size_t size, fmi2FMUstate* s)
{
    (void)bytes;
    (void)size;
    (void)s;
    return not_provided(c, "fmi2DeSerializeFMUstate: not provided");
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[], size_t nUnknown,
                                               const fmi2ValueReference vKnown[], size_t nKnown,
                                               const fmi2Real dvKnown[], fmi2Real dvUnknown[])
{
    (void)vUnknown;
    (void)nUnknown;
    (void)vKnown;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return not_provided(c, "fmi2GetDirectionalDerivative: not provided");
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                              const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return not_provided(c, "fmi2SetRealInputDerivatives: not provided");
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                               const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)nvr;
    (void)order;
    (void)value;
    return not_provided(c, "fmi2GetRealOutputDerivatives: not provided");
}

/* ============================== FMI 3.0 (co-simulation) ======================================= */

#include <stdbool.h>
#include <stdint.h>

typedef void* fmi3Instance;
typedef void* fmi3FMUState;
typedef uint32_t fmi3ValueReference;
typedef float fmi3Float32;
typedef double fmi3Float64;
typedef int8_t fmi3Int8;
typedef uint8_t fmi3UInt8;
typedef int16_t fmi3Int16;
typedef uint16_t fmi3UInt16;
typedef int32_t fmi3Int32;
typedef uint32_t fmi3UInt32;
typedef int64_t fmi3Int64;
typedef uint64_t fmi3UInt64;
typedef bool fmi3Boolean;
typedef char fmi3Char;
typedef const fmi3Char* fmi3String;
typedef uint8_t fmi3Byte;
typedef const fmi3Byte* fmi3Binary;
typedef bool fmi3Clock;

typedef enum { fmi3OK, fmi3Warning, fmi3Discard, fmi3Error, fmi3Fatal } fmi3Status;
typedef enum { fmi3IntervalNotYetKnown, fmi3IntervalUnchanged, fmi3IntervalChanged } fmi3IntervalQualifier;
typedef enum { fmi3Independent, fmi3Constant, fmi3Fixed, fmi3Tunable, fmi3Discrete, fmi3Dependent } fmi3DependencyKind;

typedef void (*fmi3IntermediateUpdateCallback)(fmi3InstanceEnvironment, fmi3Float64, fmi3Boolean, fmi3Boolean,
                                               fmi3Boolean, fmi3Boolean, fmi3Boolean*, fmi3Float64*);
typedef void (*fmi3ClockUpdateCallback)(fmi3InstanceEnvironment);
typedef void (*fmi3LockPreemptionCallback)(void);
typedef void (*fmi3UnlockPreemptionCallback)(void);

/* The FMI 2.0 helpers above serve FMI 3.0 too: the status values 0-4 mean the same, and a value
 * reference is an unsigned 32-bit integer in both. */
static fmi3Status status3(fmi2Status status) { return (fmi3Status)status; }

#define SERVED3(inst, states, what)                                                                \
    do {                                                                                           \
        if ((inst) == NULL) return fmi3Error;                                                      \
        if ((inst)->fatal) return fmi3Fatal;                                                       \
        if (!((inst)->state & (states))) return status3(out_of_order((inst), (what)));             \
    } while (0)

EXPORT const char* fmi3GetVersion(void) { return "3.0"; }

EXPORT fmi3Status fmi3SetDebugLogging(fmi3Instance instance, fmi3Boolean loggingOn, size_t nCategories,
                                      const fmi3String categories[])
{
    (void)nCategories;
    (void)categories;
    if (instance == NULL) return fmi3Error;
    ((Instance*)instance)->logging = loggingOn;
    return fmi3OK;
}

static void refuse3(fmi3LogMessageCallback logger, fmi3InstanceEnvironment environment, const char* message)
{
    if (logger != NULL) logger(environment, fmi3Error, "logStatusError", message);
}

EXPORT fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                                 fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                                 fmi3InstanceEnvironment instanceEnvironment,
                                                 fmi3LogMessageCallback logMessage)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    refuse3(logMessage, instanceEnvironment, "only co-simulation is provided");
    return NULL;
}

EXPORT fmi3Instance fmi3InstantiateScheduledExecution(fmi3String instanceName, fmi3String instantiationToken,
                                                      fmi3String resourcePath, fmi3Boolean visible,
                                                      fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
                                                      fmi3LogMessageCallback logMessage,
                                                      fmi3ClockUpdateCallback clockUpdate,
                                                      fmi3LockPreemptionCallback lockPreemption,
                                                      fmi3UnlockPreemptionCallback unlockPreemption)
{
    (void)instanceName;
    (void)instantiationToken;
    (void)resourcePath;
    (void)visible;
    (void)loggingOn;
    (void)clockUpdate;
    (void)lockPreemption;
    (void)unlockPreemption;
    refuse3(logMessage, instanceEnvironment, "only co-simulation is provided");
    return NULL;
}

EXPORT fmi3Instance fmi3InstantiateCoSimulation(fmi3String instanceName, fmi3String instantiationToken,
                                                fmi3String resourcePath, fmi3Boolean visible, fmi3Boolean loggingOn,
                                                fmi3Boolean eventModeUsed, fmi3Boolean earlyReturnAllowed,
                                                const fmi3ValueReference requiredIntermediateVariables[],
                                                size_t nRequiredIntermediateVariables,
                                                fmi3InstanceEnvironment instanceEnvironment,
                                                fmi3LogMessageCallback logMessage,
                                                fmi3IntermediateUpdateCallback intermediateUpdate)
{
    (void)earlyReturnAllowed;
    (void)requiredIntermediateVariables;
    (void)nRequiredIntermediateVariables;
    (void)intermediateUpdate;
    if (eventModeUsed) {
        refuse3(logMessage, instanceEnvironment, "event mode is not provided");
        return NULL;
    }
    if (resourcePath == NULL || !ensure_python()) {
        refuse3(logMessage, instanceEnvironment, "no resource path, or no Python");
        return NULL;
    }
    Instance* inst = calloc(1, sizeof(Instance));
    if (inst == NULL) return NULL;
    inst->fmi3 = 1;
    inst->name = copy_string(instanceName != NULL ? instanceName : "");
    inst->resources = resource_path(resourcePath); /* a plain path in FMI 3.0; the trailing '/' dropped */
    inst->token = copy_string(instantiationToken != NULL ? instantiationToken : "");
    inst->visible = visible;
    inst->logging = loggingOn;
    inst->logger3 = logMessage;
    inst->environment = instanceEnvironment;
    inst->state = ST_INSTANTIATED;
    if (inst->name == NULL || inst->resources == NULL || inst->token == NULL) {
        free_instance(inst);
        return NULL;
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    inst->slave = create_slave(inst);
    fmi2Status status = inst->slave != NULL ? fmi2OK : finish(inst, NULL, "fmi3InstantiateCoSimulation");
    if (status == fmi2OK) {
        inst->strings = PyList_New(0);
        drain_log(inst);
    }
    if (status != fmi2OK || inst->strings == NULL) {
        Py_CLEAR(inst->slave);
        Py_CLEAR(inst->strings);
        PyGILState_Release(gil);
        free_instance(inst);
        return NULL;
    }
    PyGILState_Release(gil);
    return inst;
}

EXPORT void fmi3FreeInstance(fmi3Instance instance) { fmi2FreeInstance(instance); }

EXPORT fmi3Status fmi3EnterInitializationMode(fmi3Instance instance, fmi3Boolean toleranceDefined,
                                              fmi3Float64 tolerance, fmi3Float64 startTime,
                                              fmi3Boolean stopTimeDefined, fmi3Float64 stopTime)
{
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    Instance* inst = (Instance*)instance;
    SERVED3(inst, ST_INSTANTIATED, "fmi3EnterInitializationMode");
    inst->last_successful_time = startTime;
    PyGILState_STATE gil = PyGILState_Ensure();
    fmi2Status status = finish(inst, PyObject_CallMethod(inst->slave, "setup_experiment", "d", startTime),
                               "fmi3EnterInitializationMode");
    if (status == fmi2OK)
        status = finish(inst, PyObject_CallMethod(inst->slave, "enter_initialization_mode", NULL),
                        "fmi3EnterInitializationMode");
    PyGILState_Release(gil);
    if (status == fmi2OK) inst->state = ST_INITIALIZATION;
    return status3(status);
}

EXPORT fmi3Status fmi3ExitInitializationMode(fmi3Instance instance)
{
    return status3(call_no_args((Instance*)instance, "exit_initialization_mode", "fmi3ExitInitializationMode",
                                ST_INITIALIZATION, ST_STEP));
}

EXPORT fmi3Status fmi3EnterEventMode(fmi3Instance instance)
{
    return status3(not_provided(instance, "fmi3EnterEventMode: event mode is not provided"));
}

EXPORT fmi3Status fmi3Terminate(fmi3Instance instance)
{
    return status3(call_no_args((Instance*)instance, "terminate", "fmi3Terminate", ST_STEP, ST_TERMINATED));
}

EXPORT fmi3Status fmi3Reset(fmi3Instance instance) { return status3(fmi2Reset(instance)); }

/* Scalar variables only: one value per reference. */
#define SCALARS(inst, nvr, nValues, what)                                                          \
    do {                                                                                           \
        if ((nValues) != (nvr)) {                                                                  \
            if ((inst) != NULL) host_log((inst), fmi2Error, "logStatusError", what ": not one value per reference"); \
            return fmi3Error;                                                                      \
        }                                                                                          \
    } while (0)

static void to_int32(PyObject* item, void* out, size_t i) { ((fmi3Int32*)out)[i] = (fmi3Int32)PyLong_AsLong(item); }
static void to_bool3(PyObject* item, void* out, size_t i)
{
    int truth = PyObject_IsTrue(item);
    ((fmi3Boolean*)out)[i] = truth > 0;
}
static PyObject* from_int32(const void* in, size_t i) { return PyLong_FromLong(((const fmi3Int32*)in)[i]); }
static PyObject* from_bool3(const void* in, size_t i) { return PyBool_FromLong(((const fmi3Boolean*)in)[i]); }

EXPORT fmi3Status fmi3GetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                 fmi3Float64 values[], size_t nValues)
{
    SCALARS((Instance*)instance, nvr, nValues, "fmi3GetFloat64");
    return status3(get_values((Instance*)instance, "get_float64", "fmi3GetFloat64", vr, nvr, to_real, values));
}

EXPORT fmi3Status fmi3SetFloat64(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                 const fmi3Float64 values[], size_t nValues)
{
    SCALARS((Instance*)instance, nvr, nValues, "fmi3SetFloat64");
    return status3(set_values((Instance*)instance, "set_float64", "fmi3SetFloat64", vr, nvr, from_real, values));
}

EXPORT fmi3Status fmi3GetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Int32 values[],
                               size_t nValues)
{
    SCALARS((Instance*)instance, nvr, nValues, "fmi3GetInt32");
    return status3(get_values((Instance*)instance, "get_int32", "fmi3GetInt32", vr, nvr, to_int32, values));
}

EXPORT fmi3Status fmi3SetInt32(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Int32 values[], size_t nValues)
{
    SCALARS((Instance*)instance, nvr, nValues, "fmi3SetInt32");
    return status3(set_values((Instance*)instance, "set_int32", "fmi3SetInt32", vr, nvr, from_int32, values));
}

EXPORT fmi3Status fmi3GetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                 fmi3Boolean values[], size_t nValues)
{
    SCALARS((Instance*)instance, nvr, nValues, "fmi3GetBoolean");
    return status3(get_values((Instance*)instance, "get_boolean", "fmi3GetBoolean", vr, nvr, to_bool3, values));
}

EXPORT fmi3Status fmi3SetBoolean(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                 const fmi3Boolean values[], size_t nValues)
{
    SCALARS((Instance*)instance, nvr, nValues, "fmi3SetBoolean");
    return status3(set_values((Instance*)instance, "set_boolean", "fmi3SetBoolean", vr, nvr, from_bool3, values));
}

EXPORT fmi3Status fmi3GetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3String values[],
                                size_t nValues)
{
    SCALARS((Instance*)instance, nvr, nValues, "fmi3GetString");
    Instance* inst = (Instance*)instance;
    SERVED3(inst, ST_GET, "fmi3GetString");
    PyGILState_STATE gil = PyGILState_Ensure();
    PyList_SetSlice(inst->strings, 0, PyList_GET_SIZE(inst->strings), NULL); /* the last call's strings */
    PyGILState_Release(gil);
    StringTarget target = {inst, values};
    return status3(get_values(inst, "get_string", "fmi3GetString", vr, nvr, to_string, &target));
}

EXPORT fmi3Status fmi3SetString(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const fmi3String values[], size_t nValues)
{
    SCALARS((Instance*)instance, nvr, nValues, "fmi3SetString");
    return status3(set_values((Instance*)instance, "set_string", "fmi3SetString", vr, nvr, from_string, values));
}

/* The types this FMU has no variables of: nothing to get or set, so any reference is an error. */
#define NO_VARIABLES_OF(type, Type)                                                                \
    EXPORT fmi3Status fmi3Get##Type(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                                    type values[], size_t nValues)                                 \
    {                                                                                              \
        (void)vr;                                                                                  \
        (void)values;                                                                              \
        (void)nValues;                                                                             \
        return nvr == 0 ? fmi3OK : status3(not_provided(instance, "fmi3Get" #Type ": no such variables")); \
    }                                                                                              \
    EXPORT fmi3Status fmi3Set##Type(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, \
                                    const type values[], size_t nValues)                           \
    {                                                                                              \
        (void)vr;                                                                                  \
        (void)values;                                                                              \
        (void)nValues;                                                                             \
        return nvr == 0 ? fmi3OK : status3(not_provided(instance, "fmi3Set" #Type ": no such variables")); \
    }

NO_VARIABLES_OF(fmi3Float32, Float32)
NO_VARIABLES_OF(fmi3Int8, Int8)
NO_VARIABLES_OF(fmi3UInt8, UInt8)
NO_VARIABLES_OF(fmi3Int16, Int16)
NO_VARIABLES_OF(fmi3UInt16, UInt16)
NO_VARIABLES_OF(fmi3UInt32, UInt32)
NO_VARIABLES_OF(fmi3Int64, Int64)
NO_VARIABLES_OF(fmi3UInt64, UInt64)

EXPORT fmi3Status fmi3GetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, size_t valueSizes[],
                                fmi3Binary values[], size_t nValues)
{
    (void)vr;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return nvr == 0 ? fmi3OK : status3(not_provided(instance, "fmi3GetBinary: no such variables"));
}

EXPORT fmi3Status fmi3SetBinary(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                const size_t valueSizes[], const fmi3Binary values[], size_t nValues)
{
    (void)vr;
    (void)valueSizes;
    (void)values;
    (void)nValues;
    return nvr == 0 ? fmi3OK : status3(not_provided(instance, "fmi3SetBinary: no such variables"));
}

EXPORT fmi3Status fmi3GetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr, fmi3Clock values[])
{
    (void)vr;
    (void)values;
    return nvr == 0 ? fmi3OK : status3(not_provided(instance, "fmi3GetClock: no clocks"));
}

EXPORT fmi3Status fmi3SetClock(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                               const fmi3Clock values[])
{
    (void)vr;
    (void)values;
    return nvr == 0 ? fmi3OK : status3(not_provided(instance, "fmi3SetClock: no clocks"));
}

EXPORT fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance, fmi3ValueReference valueReference,
                                                      size_t* nDependencies)
{
    (void)valueReference;
    (void)nDependencies;
    return status3(not_provided(instance, "fmi3GetNumberOfVariableDependencies: not provided"));
}

EXPORT fmi3Status fmi3GetVariableDependencies(fmi3Instance instance, fmi3ValueReference dependent,
                                              size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                              size_t elementIndicesOfIndependents[],
                                              fmi3DependencyKind dependencyKinds[], size_t nDependencies)
{
    (void)dependent;
    (void)elementIndicesOfDependent;
    (void)independents;
    (void)elementIndicesOfIndependents;
    (void)dependencyKinds;
    (void)nDependencies;
    return status3(not_provided(instance, "fmi3GetVariableDependencies: not provided"));
}

EXPORT fmi3Status fmi3GetFMUState(fmi3Instance instance, fmi3FMUState* FMUState)
{
    (void)FMUState;
    return status3(not_provided(instance, "fmi3GetFMUState: not provided"));
}

EXPORT fmi3Status fmi3SetFMUState(fmi3Instance instance, fmi3FMUState FMUState)
{
    (void)FMUState;
    return status3(not_provided(instance, "fmi3SetFMUState: not provided"));
}

EXPORT fmi3Status fmi3FreeFMUState(fmi3Instance instance, fmi3FMUState* FMUState)
{
    (void)FMUState;
    return status3(not_provided(instance, "fmi3FreeFMUState: not provided"));
}

EXPORT fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance, fmi3FMUState FMUState, size_t* size)
{
    (void)FMUState;
    (void)size;
    return status3(not_provided(instance, "fmi3SerializedFMUStateSize: not provided"));
}

EXPORT fmi3Status fmi3SerializeFMUState(fmi3Instance instance, fmi3FMUState FMUState, fmi3Byte serializedState[],
                                        size_t size)
{
    (void)FMUState;
    (void)serializedState;
    (void)size;
    return status3(not_provided(instance, "fmi3SerializeFMUState: not provided"));
}

EXPORT fmi3Status fmi3DeserializeFMUState(fmi3Instance instance, const fmi3Byte serializedState[], size_t size,
                                          fmi3FMUState* FMUState)
{
    (void)serializedState;
    (void)size;
    (void)FMUState;
    return status3(not_provided(instance, "fmi3DeserializeFMUState: not provided"));
}

EXPORT fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                               size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                               const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                               size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return status3(not_provided(instance, "fmi3GetDirectionalDerivative: not provided"));
}

EXPORT fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance, const fmi3ValueReference unknowns[],
                                           size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                           const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                           size_t nSensitivity)
{
    (void)unknowns;
    (void)nUnknowns;
    (void)knowns;
    (void)nKnowns;
    (void)seed;
    (void)nSeed;
    (void)sensitivity;
    (void)nSensitivity;
    return status3(not_provided(instance, "fmi3GetAdjointDerivative: not provided"));
}

EXPORT fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance)
{
    return status3(not_provided(instance, "fmi3EnterConfigurationMode: no structural parameters"));
}

EXPORT fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance)
{
    return status3(not_provided(instance, "fmi3ExitConfigurationMode: no structural parameters"));
}

EXPORT fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                         fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[])
{
    (void)vr;
    (void)nvr;
    (void)intervals;
    (void)qualifiers;
    return status3(not_provided(instance, "fmi3GetIntervalDecimal: no clocks"));
}

EXPORT fmi3Status fmi3GetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                          fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                          fmi3IntervalQualifier qualifiers[])
{
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    (void)qualifiers;
    return status3(not_provided(instance, "fmi3GetIntervalFraction: no clocks"));
}

EXPORT fmi3Status fmi3GetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                      fmi3Float64 shifts[])
{
    (void)vr;
    (void)nvr;
    (void)shifts;
    return status3(not_provided(instance, "fmi3GetShiftDecimal: no clocks"));
}

EXPORT fmi3Status fmi3GetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                       fmi3UInt64 counters[], fmi3UInt64 resolutions[])
{
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    return status3(not_provided(instance, "fmi3GetShiftFraction: no clocks"));
}

EXPORT fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                         const fmi3Float64 intervals[])
{
    (void)vr;
    (void)nvr;
    (void)intervals;
    return status3(not_provided(instance, "fmi3SetIntervalDecimal: no clocks"));
}

EXPORT fmi3Status fmi3SetIntervalFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                          const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    return status3(not_provided(instance, "fmi3SetIntervalFraction: no clocks"));
}

EXPORT fmi3Status fmi3SetShiftDecimal(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                      const fmi3Float64 shifts[])
{
    (void)vr;
    (void)nvr;
    (void)shifts;
    return status3(not_provided(instance, "fmi3SetShiftDecimal: no clocks"));
}

EXPORT fmi3Status fmi3SetShiftFraction(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                       const fmi3UInt64 counters[], const fmi3UInt64 resolutions[])
{
    (void)vr;
    (void)nvr;
    (void)counters;
    (void)resolutions;
    return status3(not_provided(instance, "fmi3SetShiftFraction: no clocks"));
}

EXPORT fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance)
{
    return status3(not_provided(instance, "fmi3EvaluateDiscreteStates: event mode is not provided"));
}

EXPORT fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance, fmi3Boolean* discreteStatesNeedUpdate,
                                           fmi3Boolean* terminateSimulation,
                                           fmi3Boolean* nominalsOfContinuousStatesChanged,
                                           fmi3Boolean* valuesOfContinuousStatesChanged,
                                           fmi3Boolean* nextEventTimeDefined, fmi3Float64* nextEventTime)
{
    (void)discreteStatesNeedUpdate;
    (void)terminateSimulation;
    (void)nominalsOfContinuousStatesChanged;
    (void)valuesOfContinuousStatesChanged;
    (void)nextEventTimeDefined;
    (void)nextEventTime;
    return status3(not_provided(instance, "fmi3UpdateDiscreteStates: event mode is not provided"));
}

/* Model exchange and scheduled execution: not provided (no instance of those kinds exists). */
EXPORT fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance)
{
    return status3(not_provided(instance, "fmi3EnterContinuousTimeMode: model exchange is not provided"));
}

EXPORT fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                              fmi3Boolean* enterEventMode, fmi3Boolean* terminateSimulation)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    (void)enterEventMode;
    (void)terminateSimulation;
    return status3(not_provided(instance, "fmi3CompletedIntegratorStep: model exchange is not provided"));
}

EXPORT fmi3Status fmi3SetTime(fmi3Instance instance, fmi3Float64 time)
{
    (void)time;
    return status3(not_provided(instance, "fmi3SetTime: model exchange is not provided"));
}

EXPORT fmi3Status fmi3SetContinuousStates(fmi3Instance instance, const fmi3Float64 continuousStates[],
                                          size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    return status3(not_provided(instance, "fmi3SetContinuousStates: model exchange is not provided"));
}

EXPORT fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance, fmi3Float64 derivatives[],
                                                    size_t nContinuousStates)
{
    (void)derivatives;
    (void)nContinuousStates;
    return status3(not_provided(instance, "fmi3GetContinuousStateDerivatives: model exchange is not provided"));
}

EXPORT fmi3Status fmi3GetEventIndicators(fmi3Instance instance, fmi3Float64 eventIndicators[],
                                         size_t nEventIndicators)
{
    (void)eventIndicators;
    (void)nEventIndicators;
    return status3(not_provided(instance, "fmi3GetEventIndicators: model exchange is not provided"));
}

EXPORT fmi3Status fmi3GetContinuousStates(fmi3Instance instance, fmi3Float64 continuousStates[],
                                          size_t nContinuousStates)
{
    (void)continuousStates;
    (void)nContinuousStates;
    return status3(not_provided(instance, "fmi3GetContinuousStates: model exchange is not provided"));
}

EXPORT fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance, fmi3Float64 nominals[],
                                                    size_t nContinuousStates)
{
    (void)nominals;
    (void)nContinuousStates;
    return status3(not_provided(instance, "fmi3GetNominalsOfContinuousStates: model exchange is not provided"));
}

EXPORT fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance, size_t* nEventIndicators)
{
    (void)nEventIndicators;
    return status3(not_provided(instance, "fmi3GetNumberOfEventIndicators: model exchange is not provided"));
}

EXPORT fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance, size_t* nContinuousStates)
{
    (void)nContinuousStates;
    return status3(not_provided(instance, "fmi3GetNumberOfContinuousStates: model exchange is not provided"));
}

EXPORT fmi3Status fmi3ActivateModelPartition(fmi3Instance instance, fmi3ValueReference clockReference,
                                             fmi3Float64 activationTime)
{
    (void)clockReference;
    (void)activationTime;
    return status3(not_provided(instance, "fmi3ActivateModelPartition: scheduled execution is not provided"));
}

/* Co-simulation proper. */
EXPORT fmi3Status fmi3EnterStepMode(fmi3Instance instance)
{
    Instance* inst = (Instance*)instance;
    SERVED3(inst, ST_STEP, "fmi3EnterStepMode");
    return fmi3OK;
}

EXPORT fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance, const fmi3ValueReference vr[], size_t nvr,
                                           const fmi3Int32 orders[], fmi3Float64 values[], size_t nValues)
{
    (void)vr;
    (void)nvr;
    (void)orders;
    (void)values;
    (void)nValues;
    return status3(not_provided(instance, "fmi3GetOutputDerivatives: not provided"));
}

EXPORT fmi3Status fmi3DoStep(fmi3Instance instance, fmi3Float64 currentCommunicationPoint,
                             fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                             fmi3Boolean* eventHandlingNeeded, fmi3Boolean* terminateSimulation,
                             fmi3Boolean* earlyReturn, fmi3Float64* lastSuccessfulTime)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance* inst = (Instance*)instance;
    SERVED3(inst, ST_STEP, "fmi3DoStep");
    if (!step_is_sound(inst, "fmi3DoStep", currentCommunicationPoint, communicationStepSize)) {
        if (lastSuccessfulTime != NULL) *lastSuccessfulTime = inst->last_successful_time;
        return fmi3Error;
    }
    PyGILState_STATE gil = PyGILState_Ensure();
    PyObject* result = PyObject_CallMethod(inst->slave, "do_step", "dd", currentCommunicationPoint,
                                           communicationStepSize);
    /* the slave answers True / False (it accepted the step or wants to stop), or pythonfmu3's
     * Fmi3StepResult, whose terminateSimulation field says the same */
    int accepted = 0;
    if (result != NULL) {
        if (PyTuple_Check(result) && PyTuple_GET_SIZE(result) >= 3) {
            int stop = PyObject_IsTrue(PyTuple_GET_ITEM(result, 2));
            accepted = stop == 0;
        } else {
            accepted = PyObject_IsTrue(result) > 0;
        }
        if (PyErr_Occurred()) PyErr_Clear();
    }
    fmi2Status status = finish(inst, result, "fmi3DoStep");
    PyGILState_Release(gil);
    if (eventHandlingNeeded != NULL) *eventHandlingNeeded = false;
    if (earlyReturn != NULL) *earlyReturn = false;
    if (terminateSimulation != NULL) *terminateSimulation = status == fmi2OK && !accepted;
    if (status == fmi2OK && accepted) inst->last_successful_time = currentCommunicationPoint + communicationStepSize;
    if (lastSuccessfulTime != NULL) *lastSuccessfulTime = inst->last_successful_time;
    return status3(status);
}
