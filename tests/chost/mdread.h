/* Reading an extracted FMU's modelDescription.xml in the plain C hosts (fmuload.h, fmi3check.c): the
 * model identifier, GUID or instantiation token, and value references, by a plain text search (our FMUs
 * write name="..." before valueReference="..."). */
#ifndef MDREAD_H
#define MDREAD_H

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* modelDescription.xml of an extracted FMU, read once per call into a static buffer */
static const char *model_description(const char *dir) {
    static char buf[1 << 20];
    char path[4096];
    size_t n;
    FILE *f;
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    f = fopen(path, "rb");
    if (!f) { fprintf(stderr, "cannot open %s\n", path); exit(1); }
    n = fread(buf, 1, sizeof buf - 1, f);
    fclose(f);
    buf[n] = 0;
    return buf;
}

/* the value of attribute `attr` ("name=\"") in the model description, into out */
static void md_attribute(const char *dir, const char *attr, char *out, size_t size) {
    const char *p = strstr(model_description(dir), attr);
    size_t k;
    if (!p) { fprintf(stderr, "%s/modelDescription.xml has no %s\n", dir, attr); exit(1); }
    p += strlen(attr);
    k = strcspn(p, "\"");
    snprintf(out, size, "%.*s", (int)(k < size ? k : size - 1), p);
}

/* the value reference of variable `name` (fmi2ValueReference and fmi3ValueReference alike) */
static unsigned int vref(const char *dir, const char *name) {
    char pat[256];
    const char *p;
    snprintf(pat, sizeof pat, "name=\"%s\"", name);
    p = strstr(model_description(dir), pat);
    if (!p) { fprintf(stderr, "%s has no variable %s\n", dir, name); exit(1); }
    p = strstr(p, "valueReference=\"");
    return (unsigned int)strtoul(p + 16, NULL, 10);
}

#endif
