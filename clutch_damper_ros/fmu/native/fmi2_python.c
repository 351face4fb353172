/* The FMU's binary: FMI 2.0 co-simulation entry points that run the pythonfmu slave class in
 * the process's Python (clutch_damper_ros, doc/fmu.md).
 *
 * Written for this project in place of pythonfmu 0.7.0's prebuilt wrapper, which releases its
 * interpreter holder twice at process exit (a static std::shared_ptr destroyed by the static
 * destructors, then reset by the library's unload hook): glibc aborted the host at exit in most
 * runs ("corrupted double-linked list", exit 134).  Here nothing Python-related is freed at
 * exit, and every reference is owned by exactly one place:
 *
 * - the interpreter: the host's own when it is Python (fmpy, libcosimpy, a script); otherwise
 *   started at the first fmi2Instantiate and kept until the process ends (never finalised: a
 *   host may unload the library while numba's and LLVM's state lives in that interpreter);
 * - an instance: the slave object and its class, released in fmi2FreeInstance only;
 * - strings handed to the host by fmi2GetString: kept until the next call of that instance.
 *
 * The slave is pythonfmu's Python class (Fmi2Slave): its get_real / set_real / do_step / ...
 * methods and its log queue.  FMU state and its serialisation are not supported (the model
 * description says so: canGetAndSetFMUstate false), nor directional derivatives.
 *
 * The FMI 2.0 types are declared here as the standard defines them (FMI 2.0.x, section 2.1). */

#define PY_SSIZE_T_CLEAN
#include <Python.h>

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

typedef struct {
    PyObject* slave;      /* owned */
    PyObject* strings;    /* owned list: the last fmi2GetString's bytes */
    char* name;
    char* resources;
    int visible;
    int logging;
    int fatal;            /* after a fatal status only fmi2FreeInstance is served */
    int terminated_by_slave;
    double last_successful_time;
    fmi2CallbackLogger logger;
    fmi2ComponentEnvironment environment;
} Instance;

/* ---------------------------------------------------------------------------------------------- */

static void host_log(Instance* inst, fmi2Status status, const char* category, const char* message)
{
    if (inst->logger != NULL && (inst->logging || status >= fmi2Warning)) {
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

/* After a call into Python (the GIL held): fmi2OK, or the pending exception reported as fatal. */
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
    PyObject* text = value != NULL ? PyObject_Repr(value) : NULL;
    const char* utf8 = text != NULL ? PyUnicode_AsUTF8(text) : NULL;
    char message[2048];
    snprintf(message, sizeof message, "%s: %s", what, utf8 != NULL ? utf8 : "unknown Python error");
    if (PyErr_Occurred()) PyErr_Clear();
    Py_XDECREF(text);
    Py_XDECREF(type);
    Py_XDECREF(value);
    Py_XDECREF(traceback);
    drain_log(inst);
    host_log(inst, fmi2Fatal, "logStatusFatal", message);
    inst->fatal = 1;
    return fmi2Fatal;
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

/* The slave object: clutch_damper_ros.fmu.bridge.instantiate(resources, name, visible). */
static PyObject* create_slave(Instance* inst)
{
    PyObject* bridge = PyImport_ImportModule("clutch_damper_ros.fmu.bridge");
    if (bridge == NULL) return NULL;
    PyObject* slave = PyObject_CallMethod(bridge, "instantiate", "ssi", inst->resources, inst->name, inst->visible);
    Py_DECREF(bridge);
    return slave;
}

static void free_instance(Instance* inst)
{
    free(inst->name);
    free(inst->resources);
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
    ((Instance*)c)->logging = loggingOn != 0;
    return fmi2OK;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                                     fmi2String fmuResourceLocation, const fmi2CallbackFunctions* functions,
                                     fmi2Boolean visible, fmi2Boolean loggingOn)
{
    (void)fmuGUID;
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
    inst->visible = visible != 0;
    inst->logging = loggingOn != 0;
    inst->logger = logger;
    inst->environment = environment;
    if (inst->name == NULL || inst->resources == NULL) {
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

#define SERVED(inst)                                                                               \
    do {                                                                                           \
        if ((inst) == NULL) return fmi2Error;                                                      \
        if ((inst)->fatal) return fmi2Fatal;                                                       \
    } while (0)

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                                      fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance* inst = (Instance*)c;
    SERVED(inst);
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

static fmi2Status call_no_args(Instance* inst, const char* method, const char* what)
{
    SERVED(inst);
    PyGILState_STATE gil = PyGILState_Ensure();
    fmi2Status status = finish(inst, PyObject_CallMethod(inst->slave, method, NULL), what);
    PyGILState_Release(gil);
    return status;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    return call_no_args((Instance*)c, "enter_initialization_mode", "fmi2EnterInitializationMode");
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    return call_no_args((Instance*)c, "exit_initialization_mode", "fmi2ExitInitializationMode");
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    return call_no_args((Instance*)c, "terminate", "fmi2Terminate");
}

/* A new slave object in place of the old: the state right after fmi2Instantiate. */
EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    Instance* inst = (Instance*)c;
    SERVED(inst);
    PyGILState_STATE gil = PyGILState_Ensure();
    drain_log(inst);
    PyObject* fresh = create_slave(inst);
    fmi2Status status = fmi2OK;
    if (fresh == NULL) {
        status = finish(inst, NULL, "fmi2Reset");
    } else {
        Py_SETREF(inst->slave, fresh);
        inst->terminated_by_slave = 0;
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
    SERVED(inst);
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
    SERVED(inst);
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
    SERVED(inst);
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

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                             fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    (void)noSetFMUStatePriorToCurrentPoint;
    Instance* inst = (Instance*)c;
    SERVED(inst);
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
