/* The call-script mode of fmi_host: replays FMI call sequences, one call per line, so that
 * generated sequences (tests/reliability's fuzzing, tests/native's sanitizer and valgrind runs) can
 * be run in a process with no Python in it.
 *
 *   # a comment; blank lines are skipped
 *   FUNCTION ARGUMENTS... [-> STATUS[|STATUS...]]
 *
 * FUNCTION is the FMI function name with or without its fmi2/fmi3 prefix, compared case-blind
 * (fmi2GetFMUstate and GetFMUState are the same line).  I is an instance slot (0..15), S an FMU
 * state slot and B a serialization buffer slot (0..31); REF is a value reference or a variable name.
 *
 *   Instantiate I [NAME [TOKEN [LOGGING_ON [VISIBLE]]]]   (TOKEN "-": the model description's)
 *   FreeInstance I          SetupExperiment I TOL_DEFINED TOL START STOP_DEFINED STOP   (FMI 2.0)
 *   EnterInitializationMode I [TOL_DEFINED TOL START STOP_DEFINED STOP]   (FMI 2.0: no arguments)
 *   ExitInitializationMode I      DoStep I T H [NO_SET_STATE_PRIOR]      Terminate I      Reset I
 *   Set<Type> I REF VALUE [REF VALUE ...]      Get<Type> I REF [REF ...]
 *       Type: Real, Integer, Boolean (FMI 2.0); Float64, Float32, [U]Int8..64, Boolean (FMI 3.0)
 *   GetFMUstate I S   SetFMUstate I S   FreeFMUstate I S   SerializedFMUstateSize I S
 *   SerializeFMUstate I S B  (sized by SerializedFMUstateSize)   DeSerializeFMUstate I B S
 *   SetDebugLogging I ON [CATEGORY ...]   GetRealStatus I KIND   GetBooleanStatus I KIND  (FMI 2.0)
 *   host directives: corrupt B OFFSET BYTE  (byte OFFSET modulo the size)   truncate B SIZE
 * Model Exchange:
 *   InstantiateModelExchange I [NAME [TOKEN [LOGGING_ON [VISIBLE]]]]   (FMI 2.0: fmi2Instantiate with
 *       fmi2ModelExchange)      SetTime I T      EnterEventMode I      EnterContinuousTimeMode I
 *   NewDiscreteStates I  (FMI 3.0: UpdateDiscreteStates; either name in both versions; prints
 *       "= NEED_UPDATE TERMINATE NOMINALS_CHANGED VALUES_CHANGED NEXT_DEFINED NEXT_TIME")
 *   CompletedIntegratorStep I [NO_SET_STATE_PRIOR]   (prints "= ENTER_EVENT_MODE TERMINATE")
 *   SetContinuousStates I [X ...]   (n = the number of values given)
 *   GetContinuousStates I [N]   GetDerivatives I [N]  (FMI 3.0: GetContinuousStateDerivatives)
 *   GetNominalsOfContinuousStates I [N]   GetEventIndicators I [N]
 *       N: the array length passed (default: the model description's number of continuous states,
 *       or of event indicators)
 *
 * Each call prints "LINE: FUNCTION STATUS [= VALUES]" on stdout (reals with %.17g).  Without an
 * expectation any status is accepted.  At the end the host frees every state and instance left. */
#include "host_script.h"

#include <ctype.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

enum { MAX_TOKENS = 256 };

typedef struct {
    void *states[HOST_MAX_STATES];
    int state_owner[HOST_MAX_STATES];
    unsigned char *buffers[HOST_MAX_BUFFERS];
    size_t buffer_size[HOST_MAX_BUFFERS];
    long line;
    int parse_error;
    char values[1 << 14]; /* what the current call returned, printed after its status */
    size_t values_length;
} Script;

static void emit(Script *s, const char *format, ...)
{
    va_list args;
    int n;
    if (s->values_length >= sizeof s->values) {
        return;
    }
    va_start(args, format);
    n = vsnprintf(s->values + s->values_length, sizeof s->values - s->values_length, format, args);
    va_end(args);
    s->values_length += n > 0 ? (size_t)n : 0;
}

static int same(const char *a, const char *b)
{
    for (; *a && *b; a++, b++) {
        if (tolower((unsigned char)*a) != tolower((unsigned char)*b)) {
            return 0;
        }
    }
    return *a == *b;
}

static int syntax(Script *s, const char *what, const char *text)
{
    fprintf(stderr, "fmi_host: script line %ld: %s \"%s\"\n", s->line, what, text ? text : "");
    s->parse_error = 1;
    return -1;
}

static int slot_of(Script *s, const char *text, int limit)
{
    char *end;
    long value = text ? strtol(text, &end, 10) : -1;
    if (!text || *end != '\0' || value < 0 || value >= limit) {
        return syntax(s, "expected a slot number in range but was", text);
    }
    return (int)value;
}

static double real_of(Script *s, const char *text)
{
    char *end;
    double value = text ? strtod(text, &end) : 0.0;
    if (!text || *end != '\0' || end == text) {
        syntax(s, "expected a number but was", text);
    }
    return value;
}

static long long integer_of(Script *s, const char *text)
{
    char *end;
    long long value;
    if (text && (strcmp(text, "true") == 0 || strcmp(text, "false") == 0)) {
        return text[0] == 't';
    }
    value = text ? strtoll(text, &end, 0) : 0;
    if (!text || *end != '\0' || end == text) {
        syntax(s, "expected an integer but was", text);
    }
    return value;
}

static unsigned reference_of(Script *s, const Host *h, const char *text)
{
    const ModelVariable *v = text ? md_find(h->md, text) : NULL;
    char *end;
    unsigned long vr;
    if (v) {
        return v->vr;
    }
    vr = text ? strtoul(text, &end, 10) : 0;
    if (!text || *end != '\0' || end == text) {
        syntax(s, "expected a value reference or a variable name but was", text);
    }
    return (unsigned)vr;
}

static void print_value(Script *s, ValueType type, Value v)
{
    if (type == VT_FLOAT64 || type == VT_FLOAT32) {
        emit(s, " %.17g", v.f);
    } else if (type == VT_UINT8 || type == VT_UINT16 || type == VT_UINT32 || type == VT_UINT64) {
        emit(s, " %llu", (unsigned long long)v.u);
    } else {
        emit(s, " %lld", (long long)v.i);
    }
}

static const char *const TYPE_WORDS[] = {"Real", "Integer", "Boolean", "Float64", "Float32", "Int8", "UInt8",
                                         "Int16", "UInt16", "Int32", "UInt32", "Int64", "UInt64", NULL};

/* Whether `name` is Set<Type> or Get<Type> of either FMI version. */
static int accessor(const char *name)
{
    int i;
    char verb[4] = {0};
    if (strlen(name) < 4) {
        return 0;
    }
    memcpy(verb, name, 3);
    if (!same(verb, "Set") && !same(verb, "Get")) {
        return 0;
    }
    for (i = 0; TYPE_WORDS[i]; i++) {
        if (same(name + 3, TYPE_WORDS[i])) {
            return 1;
        }
    }
    return 0;
}

/* Set<Type> / Get<Type>: returns the status, or -1 on a syntax error. */
static int access_values(Script *s, Host *h, const char *name, int slot, char **args, int n_args)
{
    int setter = (name[0] == 'S' || name[0] == 's');
    ValueType type = VT_UNSUPPORTED;
    unsigned vr[MAX_TOKENS];
    Value values[MAX_TOKENS];
    int i, n = setter ? n_args / 2 : n_args, status;
    for (i = 0; TYPE_WORDS[i]; i++) {
        if (same(name + 3, TYPE_WORDS[i])) {
            type = md_type_of(TYPE_WORDS[i], h->md->fmi_version);
        }
    }
    if (type == VT_UNSUPPORTED) {
        return syntax(s, "no such accessor in this FMI version:", name);
    }
    if (setter && n_args % 2 != 0) {
        return syntax(s, "expected REF VALUE pairs after", name);
    }
    for (i = 0; i < n; i++) {
        vr[i] = reference_of(s, h, args[setter ? 2 * i : i]);
        if (setter && (type == VT_FLOAT64 || type == VT_FLOAT32)) {
            values[i].f = real_of(s, args[2 * i + 1]);
        } else if (setter) {
            values[i].i = integer_of(s, args[2 * i + 1]);
        }
    }
    if (s->parse_error) {
        return -1;
    }
    status = setter ? h->ops->set_values(h, slot, type, (size_t)n, vr, values)
                    : h->ops->get_values(h, slot, type, (size_t)n, vr, values);
    if (!setter && status <= HOST_WARNING) {
        emit(s, " =");
        for (i = 0; i < n; i++) {
            print_value(s, type, values[i]);
        }
    }
    return status;
}

static int status_kind(Script *s, const char *text)
{
    static const char *const kinds[] = {"DoStepStatus", "PendingStatus", "LastSuccessfulTime", "Terminated"};
    int k;
    for (k = 0; k < 4; k++) {
        if (text && (same(text, kinds[k]) || (text[0] - '0' == k && text[1] == '\0'))) {
            return k;
        }
    }
    return syntax(s, "expected a status kind (DoStepStatus, PendingStatus, LastSuccessfulTime, Terminated)", text);
}

/* The Model Exchange calls; returns a status, -1 on a syntax error, or -2 when `name` is none of them. */
static int execute_model_exchange(Script *s, Host *h, const char *name, int slot, char **args, int n)
{
    static const char *const ARRAYS[] = {"GetContinuousStates", "GetDerivatives", "GetContinuousStateDerivatives",
                                         "GetNominalsOfContinuousStates", "GetEventIndicators", NULL};
    int status, i;
    if (same(name, "SetTime")) {
        double t = real_of(s, n > 1 ? args[1] : NULL);
        return s->parse_error ? -1 : h->ops->set_time(h, slot, t);
    }
    if (same(name, "EnterEventMode")) {
        return h->ops->enter_event_mode(h, slot);
    }
    if (same(name, "EnterContinuousTimeMode")) {
        return h->ops->enter_continuous_time_mode(h, slot);
    }
    if (same(name, "NewDiscreteStates") || same(name, "UpdateDiscreteStates")) {
        EventInfo e;
        status = h->ops->new_discrete_states(h, slot, &e);
        if (status <= HOST_WARNING) {
            emit(s, " = %d %d %d %d %d %.17g", e.discrete_states_need_update, e.terminate_simulation,
                 e.nominals_changed, e.values_changed, e.next_event_time_defined, e.next_event_time);
        }
        return status;
    }
    if (same(name, "CompletedIntegratorStep")) {
        int event = 0, terminate = 0, prior = n > 1 ? (int)integer_of(s, args[1]) : 1;
        if (s->parse_error) {
            return -1;
        }
        status = h->ops->completed_integrator_step(h, slot, prior, &event, &terminate);
        if (status <= HOST_WARNING) {
            emit(s, " = %d %d", event, terminate);
        }
        return status;
    }
    if (same(name, "SetContinuousStates")) {
        double x[MAX_TOKENS];
        for (i = 1; i < n; i++) {
            x[i - 1] = real_of(s, args[i]);
        }
        return s->parse_error ? -1 : h->ops->set_continuous_states(h, slot, x, (size_t)(n - 1));
    }
    for (i = 0; ARRAYS[i]; i++) {
        if (same(name, ARRAYS[i])) {
            int indicators = same(name, "GetEventIndicators");
            long length = n > 1 ? (long)integer_of(s, args[1]) : (long)(indicators ? h->md->n_event_indicators
                                                                                   : h->md->n_states);
            double x[MAX_TOKENS + 1];
            int k;
            if (s->parse_error || length < 0 || length > MAX_TOKENS) {
                return syntax(s, "expected an array length 0..256 after", name);
            }
            memset(x, 0, sizeof x);
            status = indicators ? h->ops->get_event_indicators(h, slot, x, (size_t)length)
                   : same(name, "GetNominalsOfContinuousStates") ? h->ops->get_nominals(h, slot, x, (size_t)length)
                   : same(name, "GetContinuousStates") ? h->ops->get_continuous_states(h, slot, x, (size_t)length)
                                                       : h->ops->get_derivatives(h, slot, x, (size_t)length);
            if (status <= HOST_WARNING) {
                emit(s, " =");
                for (k = 0; k < length; k++) {
                    emit(s, " %.17g", x[k]);
                }
            }
            return status;
        }
    }
    return -2;
}

static void forget_states_of(Script *s, int slot)
{
    int i;
    for (i = 0; i < HOST_MAX_STATES; i++) {
        if (s->states[i] && s->state_owner[i] == slot) {
            s->states[i] = NULL; /* freed with the instance */
        }
    }
}

/* Executes one call; returns its HOST_* status, or -1 on a syntax error (already reported). */
static int execute(Script *s, Host *h, const char *name, char **args, int n)
{
    const ModelDescription *md = h->md;
    const char *arg0 = n > 0 ? args[0] : NULL;
    int slot, state, buffer, status;
    size_t size = 0;
    if (same(name, "corrupt") || same(name, "truncate")) {
        buffer = slot_of(s, arg0, HOST_MAX_BUFFERS);
        if (buffer < 0 || n != (same(name, "corrupt") ? 3 : 2)) {
            return syntax(s, "expected a buffer slot and numbers after", name);
        }
        if (same(name, "corrupt") && s->buffer_size[buffer] > 0) {
            s->buffers[buffer][(size_t)integer_of(s, args[1]) % s->buffer_size[buffer]] =
                (unsigned char)integer_of(s, args[2]);
        } else if (same(name, "truncate") && (size_t)integer_of(s, args[1]) < s->buffer_size[buffer]) {
            s->buffer_size[buffer] = (size_t)integer_of(s, args[1]);
        }
        return s->parse_error ? -1 : HOST_OK;
    }
    slot = slot_of(s, arg0, HOST_MAX_INSTANCES);
    if (slot < 0) {
        return -1;
    }
    if (same(name, "Instantiate") || same(name, "InstantiateCoSimulation") || same(name, "InstantiateModelExchange")) {
        const char *token = n > 2 && strcmp(args[2], "-") != 0 ? args[2] : md->token;
        if (h->instances[slot]) {
            return syntax(s, "instance slot in use:", arg0);
        }
        return h->ops->instantiate(h, slot, n > 1 ? args[1] : md->model_identifier, token,
                                   n > 4 ? (int)integer_of(s, args[4]) : 0, n > 3 ? (int)integer_of(s, args[3]) : 1,
                                   same(name, "InstantiateModelExchange"));
    }
    if ((status = execute_model_exchange(s, h, name, slot, args, n)) != -2) {
        return status;
    }
    if (same(name, "FreeInstance")) {
        status = h->ops->free_instance(h, slot);
        forget_states_of(s, slot);
        return status;
    }
    if (same(name, "SetupExperiment") || (same(name, "EnterInitializationMode") && n == 6)) {
        if (n != 6) {
            return syntax(s, "expected I TOL_DEFINED TOL START STOP_DEFINED STOP after", name);
        }
        status = (same(name, "SetupExperiment") ? h->ops->setup_experiment : h->ops->enter_initialization_mode)(
            h, slot, (int)integer_of(s, args[1]), real_of(s, args[2]), real_of(s, args[3]),
            (int)integer_of(s, args[4]), real_of(s, args[5]));
        return s->parse_error ? -1 : status;
    }
    if (same(name, "EnterInitializationMode")) {
        return h->ops->enter_initialization_mode(h, slot, 0, 0.0, md->has_start_time ? md->start_time : 0.0, 0, 0.0);
    }
    if (same(name, "ExitInitializationMode")) {
        return h->ops->exit_initialization_mode(h, slot);
    }
    if (same(name, "DoStep")) {
        StepInfo info;
        double t = real_of(s, n > 1 ? args[1] : NULL), dt = real_of(s, n > 2 ? args[2] : NULL);
        int prior = n > 3 ? (int)integer_of(s, args[3]) : 1;
        if (s->parse_error) {
            return -1;
        }
        status = h->ops->do_step(h, slot, t, dt, prior, &info);
        if (md->fmi_version == 3) {
            emit(s, " = %d %d %d %.17g", info.event_handling_needed, info.terminate_simulation, info.early_return,
                   info.last_successful_time);
        }
        return status;
    }
    if (same(name, "Terminate")) {
        return h->ops->terminate(h, slot);
    }
    if (same(name, "Reset")) {
        return h->ops->reset(h, slot);
    }
    if (accessor(name)) {
        return access_values(s, h, name, slot, args + 1, n - 1);
    }
    if (same(name, "SetDebugLogging")) {
        if (n < 2) {
            return syntax(s, "expected I ON [CATEGORY ...] after", name);
        }
        return h->ops->set_debug_logging(h, slot, (int)integer_of(s, args[1]), (size_t)(n - 2),
                                         (const char *const *)(args + 2));
    }
    if (same(name, "GetRealStatus") || same(name, "GetBooleanStatus")) {
        Value value;
        int boolean = same(name, "GetBooleanStatus"), kind = status_kind(s, n > 1 ? args[1] : NULL);
        if (kind < 0) {
            return -1;
        }
        status = h->ops->get_status(h, slot, boolean, kind, &value);
        if (status <= HOST_WARNING) {
            print_value(s, boolean ? VT_BOOLEAN : VT_FLOAT64, value);
        }
        return status;
    }
    if (same(name, "DeSerializeFMUstate")) {
        buffer = slot_of(s, n > 1 ? args[1] : NULL, HOST_MAX_BUFFERS);
        state = slot_of(s, n > 2 ? args[2] : NULL, HOST_MAX_STATES);
        if (buffer < 0 || state < 0) {
            return -1;
        }
        status = h->ops->deserialize(h, slot, s->buffers[buffer], s->buffer_size[buffer], &s->states[state]);
        if (s->states[state]) {
            s->state_owner[state] = slot;
        }
        return status;
    }
    state = slot_of(s, n > 1 ? args[1] : NULL, HOST_MAX_STATES);
    if (state < 0) {
        return -1;
    }
    if (same(name, "GetFMUstate")) {
        status = h->ops->get_state(h, slot, &s->states[state]);
        if (s->states[state]) {
            s->state_owner[state] = slot;
        }
        return status;
    }
    if (same(name, "SetFMUstate")) {
        return h->ops->set_state(h, slot, s->states[state]);
    }
    if (same(name, "FreeFMUstate")) {
        return h->ops->free_state(h, slot, &s->states[state]);
    }
    if (same(name, "SerializedFMUstateSize")) {
        status = h->ops->serialized_size(h, slot, s->states[state], &size);
        if (status <= HOST_WARNING) {
            emit(s, " = %lu", (unsigned long)size);
        }
        return status;
    }
    if (same(name, "SerializeFMUstate")) {
        buffer = slot_of(s, n > 2 ? args[2] : NULL, HOST_MAX_BUFFERS);
        if (buffer < 0) {
            return -1;
        }
        status = h->ops->serialized_size(h, slot, s->states[state], &size);
        if (status > HOST_WARNING) {
            return status;
        }
        free(s->buffers[buffer]);
        s->buffers[buffer] = malloc(size ? size : 1);
        s->buffer_size[buffer] = size;
        return h->ops->serialize(h, slot, s->states[state], s->buffers[buffer], size);
    }
    return syntax(s, "unknown function", name);
}

/* "OK|ERROR" -> a bit set of statuses; 0 when `text` names none. */
static unsigned expected_statuses(Script *s, char *text)
{
    unsigned set = 0;
    char *name;
    for (name = strtok(text, "|"); name; name = strtok(NULL, "|")) {
        int k;
        for (k = 0; k < HOST_N_STATUS && !same(name, HOST_STATUS_NAMES[k]); k++) {
        }
        if (k == HOST_N_STATUS) {
            syntax(s, "unknown status", name);
            return 0;
        }
        set |= 1u << k;
    }
    return set;
}

int run_script(Host *h, const char *path)
{
    static Script s; /* large; one per process */
    FILE *f = fopen(path, "r");
    char line[1 << 14];
    int mismatches = 0, i;
    long calls = 0;
    if (!f) {
        fprintf(stderr, "fmi_host: cannot read script %s\n", path);
        return 2;
    }
    memset(&s, 0, sizeof s);
    while (fgets(line, sizeof line, f) && !s.parse_error) {
        char *tokens[MAX_TOKENS], *arrow, *name, *comment = strchr(line, '#');
        unsigned expected = 0;
        int n = 0, status;
        s.line++;
        if (comment) {
            *comment = '\0';
        }
        arrow = strstr(line, "->");
        if (arrow) {
            char *e = strtok(arrow + 2, " \t\r\n");
            *arrow = '\0';
            expected = e ? expected_statuses(&s, e) : 0;
            if (!expected) {
                syntax(&s, "expected a status after", "->");
                break;
            }
        }
        for (name = strtok(line, " \t\r\n"); name && n < MAX_TOKENS; name = strtok(NULL, " \t\r\n")) {
            tokens[n++] = name;
        }
        if (n == 0) {
            continue;
        }
        name = tokens[0];
        if ((strncmp(name, "fmi2", 4) == 0 || strncmp(name, "fmi3", 4) == 0)) {
            if (name[3] - '0' != h->md->fmi_version) {
                syntax(&s, "function of another FMI version:", name);
                break;
            }
            name += 4;
        }
        s.values_length = 0;
        s.values[0] = '\0';
        status = execute(&s, h, name, tokens + 1, n - 1);
        if (status < 0) {
            break;
        }
        calls++;
        printf("%ld: %s %s%s\n", s.line, tokens[0], HOST_STATUS_NAMES[status], s.values);
        fflush(stdout);
        if (expected && !(expected & (1u << status))) {
            fprintf(stderr, "fmi_host: script line %ld: %s returned %s but the script expected another status: %s\n",
                    s.line, tokens[0], HOST_STATUS_NAMES[status], h->last_message);
            mismatches++;
        }
    }
    fclose(f);
    for (i = 0; i < HOST_MAX_STATES; i++) {
        if (s.states[i] && h->instances[s.state_owner[i]]) {
            h->ops->free_state(h, s.state_owner[i], &s.states[i]);
        }
    }
    for (i = 0; i < HOST_MAX_INSTANCES; i++) {
        if (h->instances[i]) {
            h->ops->free_instance(h, i);
        }
    }
    for (i = 0; i < HOST_MAX_BUFFERS; i++) {
        free(s.buffers[i]);
    }
    printf("calls: %ld, status mismatches: %d\n", calls, mismatches);
    return s.parse_error ? 2 : mismatches ? 1 : 0;
}
