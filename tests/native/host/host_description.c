/* A tiny reader of modelDescription.xml: the FMI version, model identifier, guid or instantiation
 * token, the interfaces (Co-Simulation, Model Exchange), the numbers of continuous states and event
 * indicators, DefaultExperiment and, per variable, name -> (value reference, type, causality).
 * Not an XML parser: it scans start tags and their attributes, which is all a host of these FMUs
 * needs; the five predefined entities are decoded in attribute values. */
#include "host.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *const FMI2_TYPES[] = {"Real", NULL, NULL, NULL, NULL, NULL, "Integer", NULL, NULL, NULL,
                                         "Boolean"};
static const char *const FMI3_TYPES[] = {"Float64", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32",
                                         "UInt32", "Int64", "UInt64", "Boolean"};

ValueType md_type_of(const char *element, int fmi_version)
{
    const char *const *names = fmi_version == 2 ? FMI2_TYPES : FMI3_TYPES;
    int t;
    for (t = 0; t < VT_UNSUPPORTED; t++) {
        if (names[t] && strcmp(names[t], element) == 0) {
            return (ValueType)t;
        }
    }
    return VT_UNSUPPORTED;
}

const char *md_type_name(ValueType type, int fmi_version)
{
    const char *const *names = fmi_version == 2 ? FMI2_TYPES : FMI3_TYPES;
    return type < VT_UNSUPPORTED && names[type] ? names[type] : "unsupported";
}

static char *read_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    char *text;
    long size;
    if (!f) {
        return NULL;
    }
    if (fseek(f, 0, SEEK_END) != 0 || (size = ftell(f)) < 0 || fseek(f, 0, SEEK_SET) != 0) {
        fclose(f);
        return NULL;
    }
    text = malloc((size_t)size + 1);
    if (text && fread(text, 1, (size_t)size, f) != (size_t)size) {
        free(text);
        text = NULL;
    }
    if (text) {
        text[size] = '\0';
    }
    fclose(f);
    return text;
}

static int is_space(char c)
{
    return c == ' ' || c == '\t' || c == '\r' || c == '\n';
}

/* The end of the start tag that begins at `tag` (its '>'), honouring quoted attribute values. */
static const char *tag_end(const char *tag)
{
    char quote = 0;
    for (; *tag; tag++) {
        if (quote) {
            quote = *tag == quote ? 0 : quote;
        } else if (*tag == '"' || *tag == '\'') {
            quote = *tag;
        } else if (*tag == '>') {
            return tag;
        }
    }
    return tag;
}

/* The next start tag named `element` at or after `from` (a '<' followed by the name and a
 * delimiter), or NULL; `element` NULL matches any start tag. */
static const char *next_tag(const char *from, const char *element)
{
    size_t n = element ? strlen(element) : 0;
    for (from = strchr(from, '<'); from; from = strchr(from + 1, '<')) {
        const char *name = from + 1;
        if (*name == '/' || *name == '?' || *name == '!') {
            continue;
        }
        if (!element) {
            return from;
        }
        if (strncmp(name, element, n) == 0 && (is_space(name[n]) || name[n] == '/' || name[n] == '>')) {
            return from;
        }
    }
    return NULL;
}

/* Attribute `name` of the start tag [tag, end): a new decoded string, or NULL when absent. */
static char *attribute(const char *tag, const char *end, const char *name)
{
    size_t n = strlen(name);
    const char *p;
    for (p = tag; p + n + 2 < end; p++) {
        if (is_space(p[0]) && strncmp(p + 1, name, n) == 0) {
            const char *q = p + 1 + n;
            char quote, *out, *w;
            while (q < end && is_space(*q)) {
                q++;
            }
            if (*q != '=') {
                continue;
            }
            q++;
            while (q < end && is_space(*q)) {
                q++;
            }
            quote = *q;
            if (quote != '"' && quote != '\'') {
                continue;
            }
            q++;
            out = w = malloc((size_t)(end - q) + 1);
            if (!out) {
                return NULL;
            }
            for (; q < end && *q != quote; q++) {
                static const char *const entities[][2] = {
                    {"&amp;", "&"}, {"&lt;", "<"}, {"&gt;", ">"}, {"&quot;", "\""}, {"&apos;", "'"}};
                size_t e;
                for (e = 0; e < sizeof entities / sizeof entities[0]; e++) {
                    size_t len = strlen(entities[e][0]);
                    if (strncmp(q, entities[e][0], len) == 0) {
                        *w++ = entities[e][1][0];
                        q += len - 1;
                        break;
                    }
                }
                if (e == sizeof entities / sizeof entities[0]) {
                    *w++ = *q;
                }
            }
            *w = '\0';
            return out;
        }
    }
    return NULL;
}

static int number_attribute(const char *tag, const char *end, const char *name, double *out)
{
    char *text = attribute(tag, end, name);
    if (!text) {
        return 0;
    }
    *out = strtod(text, NULL);
    free(text);
    return 1;
}

static int add_variable(ModelDescription *md, const char *tag, const char *end, ValueType type)
{
    ModelVariable *v;
    char *vr, *causality;
    void *grown = realloc(md->variables, (md->n_variables + 1) * sizeof *md->variables);
    if (!grown) {
        return 0;
    }
    md->variables = grown;
    v = &md->variables[md->n_variables];
    v->name = attribute(tag, end, "name");
    vr = attribute(tag, end, "valueReference");
    causality = attribute(tag, end, "causality");
    if (!v->name || !vr) {
        free(v->name);
        free(vr);
        free(causality);
        return 0;
    }
    v->vr = (unsigned)strtoul(vr, NULL, 10);
    v->type = type;
    snprintf(v->causality, sizeof v->causality, "%s", causality ? causality : "local");
    free(vr);
    free(causality);
    md->n_variables++;
    return 1;
}

static int read_variables(ModelDescription *md, const char *text)
{
    const char *section = next_tag(text, "ModelVariables");
    const char *stop = section ? strstr(section, "</ModelVariables>") : NULL;
    const char *tag;
    if (!section || !stop) {
        return 0;
    }
    if (md->fmi_version == 2) {
        for (tag = next_tag(section, "ScalarVariable"); tag && tag < stop; tag = next_tag(tag + 1, "ScalarVariable")) {
            const char *end = tag_end(tag);
            const char *child = next_tag(end, NULL);
            char element[32] = "";
            sscanf(child ? child + 1 : "", "%31[A-Za-z]", element);
            if (!add_variable(md, tag, end, md_type_of(element, 2))) {
                return 0;
            }
        }
        return 1;
    }
    for (tag = next_tag(section + 1, NULL); tag && tag < stop; tag = next_tag(tag + 1, NULL)) {
        char element[32] = "";
        ValueType type;
        sscanf(tag + 1, "%31[A-Za-z0-9]", element);
        type = md_type_of(element, 3);
        if (type != VT_UNSUPPORTED || strcmp(element, "String") == 0 || strcmp(element, "Binary") == 0
            || strcmp(element, "Clock") == 0 || strcmp(element, "Enumeration") == 0) {
            if (!add_variable(md, tag, tag_end(tag), type)) {
                return 0;
            }
        }
    }
    return 1;
}

/* The number of start tags named `element` in [from, stop). */
static size_t count_tags(const char *from, const char *stop, const char *element)
{
    size_t n = 0;
    const char *tag;
    for (tag = next_tag(from, element); tag && tag < stop; tag = next_tag(tag + 1, element)) {
        n++;
    }
    return n;
}

/* Continuous states: FMI 2.0 lists their derivatives as <Unknown> in <ModelStructure><Derivatives>,
 * FMI 3.0 as <ContinuousStateDerivative> in <ModelStructure>. */
static size_t count_states(const char *text, int fmi_version)
{
    const char *structure = next_tag(text, "ModelStructure"), *derivatives, *stop;
    if (!structure) {
        return 0;
    }
    stop = strstr(structure, "</ModelStructure>");
    stop = stop ? stop : structure + strlen(structure);
    if (fmi_version == 3) {
        return count_tags(structure, stop, "ContinuousStateDerivative");
    }
    derivatives = next_tag(structure, "Derivatives");
    if (!derivatives || derivatives > stop) {
        return 0;
    }
    stop = strstr(derivatives, "</Derivatives>");
    return stop ? count_tags(derivatives, stop, "Unknown") : 0;
}

int md_read(const char *path, ModelDescription *md, char *error, size_t error_size)
{
    const char *me;
    double indicators = 0.0;
    char *text = read_file(path);
    const char *root, *root_end, *cs, *experiment;
    char *version;
    memset(md, 0, sizeof *md);
    if (!text) {
        snprintf(error, error_size, "cannot read %s", path);
        return 0;
    }
    root = next_tag(text, "fmiModelDescription");
    if (!root) {
        snprintf(error, error_size, "%s has no fmiModelDescription element", path);
        free(text);
        return 0;
    }
    root_end = tag_end(root);
    version = attribute(root, root_end, "fmiVersion");
    md->fmi_version = version && version[0] == '2' ? 2 : version && version[0] == '3' ? 3 : 0;
    md->token = attribute(root, root_end, md->fmi_version == 2 ? "guid" : "instantiationToken");
    if (number_attribute(root, root_end, "numberOfEventIndicators", &indicators) && indicators > 0.0) {
        md->n_event_indicators = (size_t)indicators;
    }
    md->n_states = count_states(text, md->fmi_version);
    me = next_tag(text, "ModelExchange");
    if (me) {
        md->has_model_exchange = 1;
        md->model_identifier = attribute(me, tag_end(me), "modelIdentifier");
    }
    cs = next_tag(text, "CoSimulation");
    if (cs) {
        char *event_mode = attribute(cs, tag_end(cs), "hasEventMode");
        const char *clock = next_tag(text, "Clock");
        double vr = 0.0;
        md->has_co_simulation = 1;
        free(md->model_identifier); /* the same as the Model Exchange one in an FMU of one binary */
        md->model_identifier = attribute(cs, tag_end(cs), "modelIdentifier");
        md->has_event_mode = event_mode && strcmp(event_mode, "true") == 0;
        free(event_mode);
        if (clock && number_attribute(clock, tag_end(clock), "valueReference", &vr)) {
            md->has_clock = 1;
            md->clock_vr = (unsigned)vr;
        }
    }
    experiment = next_tag(text, "DefaultExperiment");
    if (experiment) {
        const char *end = tag_end(experiment);
        md->has_start_time = number_attribute(experiment, end, "startTime", &md->start_time);
        md->has_stop_time = number_attribute(experiment, end, "stopTime", &md->stop_time);
        md->has_step_size = number_attribute(experiment, end, "stepSize", &md->step_size);
    }
    if (md->fmi_version == 0 || !md->token || !md->model_identifier || !read_variables(md, text)) {
        snprintf(error, error_size, "%s: expected an FMI 2.0 or 3.0 model description with "
                 "%s, modelIdentifier and ModelVariables, but fmiVersion was \"%s\"", path,
                 md->fmi_version == 3 ? "instantiationToken" : "guid", version ? version : "(missing)");
        free(version);
        free(text);
        md_free(md);
        return 0;
    }
    free(version);
    free(text);
    return 1;
}

void md_free(ModelDescription *md)
{
    size_t i;
    for (i = 0; i < md->n_variables; i++) {
        free(md->variables[i].name);
    }
    free(md->variables);
    free(md->model_identifier);
    free(md->token);
    memset(md, 0, sizeof *md);
}

const ModelVariable *md_find(const ModelDescription *md, const char *name)
{
    size_t i;
    for (i = 0; i < md->n_variables; i++) {
        if (strcmp(md->variables[i].name, name) == 0) {
            return &md->variables[i];
        }
    }
    return NULL;
}
