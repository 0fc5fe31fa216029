/* The call-script mode of fmi_host: one FMI call per line (see host_script.c and README.md). */
#ifndef HPDOB_FMI_HOST_SCRIPT_H
#define HPDOB_FMI_HOST_SCRIPT_H

#include "host.h"

/* Runs the script at `path` on `h`; 0 when every call returned the status its line expects, 1 when
 * one did not, 2 when the script cannot be read or a line cannot be parsed. */
int run_script(Host *h, const char *path);

#endif
