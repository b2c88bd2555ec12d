/*
 * simboard: the RC reader sketch on a simulated ATmega328P at 16 MHz (libsimavr), fed by a
 * simulated RC receiver, its UART bridged to a pseudo-terminal the studio opens like the
 * USB-serial adapter of a real board.
 *
 *   simboard [-l LINK] [-w A,B,C,D] [-g GAP_US] [-p PERIOD_US] [-o] FIRMWARE.elf
 *
 *   -l LINK   also make LINK a symlink to the pty (a stable port name; removed on exit)
 *   -w        the four channel widths at start, us (default 1500,1500,1000,1500)
 *   -g        the gap between one channel's falling edge and the next one's rising edge, us
 *             (default 0: the next channel rises as the previous falls, as a receiver
 *             decoding a PPM stream does)
 *   -p        the receiver's frame period, us, 10000..40000 (default 20000: 50 Hz, in
 *             step with the sketch's 20 ms print, as no two real crystals are; 22000 is
 *             a Spektrum receiver's, whose frames drift past the print)
 *   -o        start with the receiver off
 *
 * The receiver: every PERIOD_US a frame; channel 1 (D2) rises at the frame start, each
 * later channel (D3, D4, D5) rises GAP_US after the previous one falls; a pulse of width W
 * holds its pin high for W us (exactly W * 16 cycles).  Simulated time is paced to the wall
 * clock (CLOCK_MONOTONIC), so the sketch's 50 Hz lines and the studio's 0.5 s failsafe run
 * in real time.
 *
 * Commands on stdin, one a line (the receiver's take effect at its next frame):
 *   w A B C D         the four widths, us (0..4000; 0: no pulse on that channel)
 *   glitch CH US [N]  the next N frames (default 1) carry US on channel CH (1..4); 0: none
 *   off | on          the receiver off (pins held low) / on
 *   gap US            the gap between channels, us
 *   trace on|off      print a "tx" line for every line the board sends
 *   stat              print a "stat" line
 *   quit              exit
 * Replies on stdout: "pty PATH" once the pty exists; "ok" per accepted command but stat
 * (whose reply is its "stat" line), "error ..."
 * per refused one (nothing changes); "edge T" with the CLOCK_MONOTONIC time, s, of the last
 * falling edge of the first frame that carries widths set by a "w" command; "last SIM_S T"
 * at the first frame with the receiver off, SIM_S the simulated time, s, of the last
 * falling edge before; with trace on, "tx SIM_S T LINE" when the board sent LINE; "stat
 * sim_s=.. wall_s=.. frames=.. bytes=.. lines=.. behind_ms=..".
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_extint.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"

#define F_CPU 16000000u
#define CYCLES_PER_US (F_CPU / 1000000u)
#define FRAME_US 20000u
#define N_CH 4
#define FIRST_PIN 2   /* D2..D5 = PORTD2..5 */
#define MAX_WIDTH_US 4000u
#define SLICE_CYCLES (250u * CYCLES_PER_US)  /* pacing granularity: 250 us of simulated time */

static avr_t *avr;
static avr_irq_t *pin_irq[N_CH];
static int pty_master = -1;
static char link_path[4096];
static volatile sig_atomic_t stopping;

/* the receiver, as the commands set it */
static unsigned width_us[N_CH] = {1500, 1500, 1000, 1500};
static unsigned gap_us, period_us = FRAME_US;
static int receiver_on = 1;
static int glitch_ch = -1;
static unsigned glitch_us, glitch_frames;
static int report_edge;  /* a "w" command waits for its first frame */
static int was_on = 1, trace;
static double last_fall_sim, last_fall_mono;
static char tx_line[64];
static size_t tx_len;

/* the frame in flight: edges sorted by cycle */
struct edge { avr_cycle_count_t cycle; int ch; int level; int report; };
static struct edge edges[2 * N_CH];
static int n_edges, next_edge;

/* counters */
static unsigned long frames, bytes_out, lines_out;
static double behind_max_s;
static double wall0;

static double mono_s(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

static avr_cycle_count_t on_edge(avr_t *a, avr_cycle_count_t when, void *param) {
    (void)a; (void)param;
    while (next_edge < n_edges && edges[next_edge].cycle <= when) {
        const struct edge *e = &edges[next_edge++];
        avr_raise_irq(pin_irq[e->ch], (uint32_t)e->level);
        if (!e->level) last_fall_sim = (double)when / F_CPU, last_fall_mono = mono_s();
        if (e->report) printf("edge %.6f\n", mono_s());
    }
    return next_edge < n_edges ? edges[next_edge].cycle : 0;
}

/* the frame start: latch the receiver's widths and lay out this frame's edges */
static avr_cycle_count_t on_frame(avr_t *a, avr_cycle_count_t when, void *param) {
    (void)param;
    frames++;
    /* a frame longer than the period (wide glitches, a short period): its pulses end now */
    while (next_edge < n_edges) {
        const struct edge *e = &edges[next_edge++];
        if (!e->level) avr_raise_irq(pin_irq[e->ch], 0);
    }
    n_edges = next_edge = 0;
    if (was_on && !receiver_on) printf("last %.6f %.6f\n", last_fall_sim, last_fall_mono);
    was_on = receiver_on;
    if (receiver_on) {
        avr_cycle_count_t t = when;
        int last_fall = -1;
        for (int ch = 0; ch < N_CH; ch++) {
            unsigned w = width_us[ch];
            if (ch == glitch_ch && glitch_frames > 0) w = glitch_us;
            if (w > 0) {
                edges[n_edges++] = (struct edge){t, ch, 1, 0};
                edges[n_edges++] = (struct edge){t + (avr_cycle_count_t)w * CYCLES_PER_US, ch, 0, 0};
                last_fall = n_edges - 1;
            }
            t += (avr_cycle_count_t)(w > 0 ? w : 1500u) * CYCLES_PER_US
                 + (avr_cycle_count_t)gap_us * CYCLES_PER_US;
        }
        if (glitch_frames > 0 && --glitch_frames == 0) glitch_ch = -1;
        if (report_edge && last_fall >= 0) edges[last_fall].report = 1, report_edge = 0;
        /* laid out in time order; a fall and the next channel's rise may share a cycle */
        if (n_edges) {
            avr_cycle_count_t first = edges[0].cycle;
            if (first <= when) first = on_edge(a, when, NULL);
            if (first) avr_cycle_timer_register(a, first - a->cycle, on_edge, NULL);
        }
    }
    return when + (avr_cycle_count_t)period_us * CYCLES_PER_US;
}

static void on_uart_byte(avr_irq_t *irq, uint32_t value, void *param) {
    (void)irq; (void)param;
    const unsigned char c = (unsigned char)value;
    bytes_out++;
    if (c == '\n') {
        lines_out++;
        if (trace) printf("tx %.6f %.6f %.*s\n", (double)avr->cycle / F_CPU, mono_s(),
                          (int)tx_len, tx_line);
        tx_len = 0;
    } else if (tx_len < sizeof tx_line) {
        tx_line[tx_len++] = (char)c;
    }
    /* nobody reading: the pty buffer fills and the bytes are lost, as on a real adapter */
    if (write(pty_master, &c, 1) < 0 && errno != EAGAIN) perror("simboard: pty write");
}

static int parse_uint(const char *s, unsigned max, unsigned *out) {
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || end == s || *end || v < 0 || v > (long)max) return -1;
    *out = (unsigned)v;
    return 0;
}

static int parse_width(const char *s, unsigned *out) { return parse_uint(s, MAX_WIDTH_US, out); }

/* one command line; returns 0 (ok), 1 (quit), 2 (answered) or -1 (refused, nothing changed) */
static int command(char *line) {
    char *argv[8];
    int argc = 0;
    for (char *tok = strtok(line, " \t\r\n"); tok && argc < 8; tok = strtok(NULL, " \t\r\n"))
        argv[argc++] = tok;
    if (argc == 0) return -1;
    if (!strcmp(argv[0], "w") && argc == 1 + N_CH) {
        unsigned w[N_CH];
        for (int i = 0; i < N_CH; i++)
            if (parse_width(argv[1 + i], &w[i])) return -1;
        memcpy(width_us, w, sizeof w);
        report_edge = 1;
        return 0;
    }
    if (!strcmp(argv[0], "glitch") && (argc == 3 || argc == 4)) {
        unsigned ch, us, n = 1;
        if (parse_width(argv[1], &ch) || ch < 1 || ch > N_CH || parse_width(argv[2], &us))
            return -1;
        if (argc == 4 && (parse_width(argv[3], &n) || n < 1)) return -1;
        glitch_ch = (int)ch - 1, glitch_us = us, glitch_frames = n;
        return 0;
    }
    if (!strcmp(argv[0], "gap") && argc == 2) {
        unsigned g;
        if (parse_width(argv[1], &g) || g > 1000) return -1;
        gap_us = g;
        return 0;
    }
    if (!strcmp(argv[0], "off") && argc == 1) return receiver_on = 0, 0;
    if (!strcmp(argv[0], "on") && argc == 1) return receiver_on = 1, 0;
    if (!strcmp(argv[0], "trace") && argc == 2 && (!strcmp(argv[1], "on") || !strcmp(argv[1], "off")))
        return trace = !strcmp(argv[1], "on"), 0;
    if (!strcmp(argv[0], "stat") && argc == 1) {
        printf("stat sim_s=%.6f wall_s=%.6f frames=%lu bytes=%lu lines=%lu behind_ms=%.3f\n",
               (double)avr->cycle / F_CPU, mono_s() - wall0, frames, bytes_out, lines_out,
               behind_max_s * 1e3);
        return 2;
    }
    if (!strcmp(argv[0], "quit") && argc == 1) return 1;
    return -1;
}

/* read what stdin has; returns 1 on "quit" */
static int read_commands(int *stdin_open) {
    static char buf[1024];
    static size_t len;
    ssize_t n = read(STDIN_FILENO, buf + len, sizeof buf - 1 - len);
    if (n <= 0) {
        if (n == 0 || (errno != EAGAIN && errno != EINTR)) *stdin_open = 0;
        return 0;
    }
    len += (size_t)n;
    char *nl;
    while ((nl = memchr(buf, '\n', len)) != NULL) {
        *nl = '\0';
        int rc = command(buf);
        if (rc == 1) return 1;
        if (rc != 2) puts(rc == 0 ? "ok" : "error: unknown or malformed command");
        len -= (size_t)(nl + 1 - buf);
        memmove(buf, nl + 1, len);
    }
    if (len == sizeof buf - 1) len = 0;  /* a line longer than the buffer: dropped */
    return 0;
}

/* the CPU sleeps: simavr's default sleeps the wall clock away; the pacing below does that */
static void no_sleep(avr_t *a, avr_cycle_count_t how_long) { (void)a; (void)how_long; }

static void on_signal(int sig) { (void)sig; stopping = 1; }

static void usage(void) {
    fputs("usage: simboard [-l LINK] [-w A,B,C,D] [-g GAP_US] [-p PERIOD_US] [-o] FIRMWARE.elf\n",
          stderr);
    exit(2);
}

int main(int argc, char **argv) {
    int opt;
    const char *link_arg = NULL;
    while ((opt = getopt(argc, argv, "l:w:g:p:o")) != -1) {
        switch (opt) {
        case 'l': link_arg = optarg; break;
        case 'w': {
            char cmd[256];
            snprintf(cmd, sizeof cmd, "w %s", optarg);
            for (char *c = cmd; *c; c++) if (*c == ',') *c = ' ';
            if (command(cmd) != 0) usage();
            report_edge = 0;
            break;
        }
        case 'g': if (parse_width(optarg, &gap_us) || gap_us > 1000) usage(); break;
        case 'p':
            if (parse_uint(optarg, 40000, &period_us) || period_us < 10000) usage();
            break;
        case 'o': receiver_on = 0; break;
        default: usage();
        }
    }
    if (optind != argc - 1) usage();
    setvbuf(stdout, NULL, _IOLBF, 0);

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    /* simavr's loader reports on stdout: keep stdout for the replies */
    fflush(stdout);
    const int saved_stdout = dup(STDOUT_FILENO);
    dup2(STDERR_FILENO, STDOUT_FILENO);
    const int loaded = elf_read_firmware(argv[optind], &fw);
    strcpy(fw.mmcu, "atmega328p");
    fw.frequency = F_CPU;
    avr = avr_make_mcu_by_name(fw.mmcu);
    if (avr) {
        avr_init(avr);
        avr->log = LOG_ERROR;
        avr->sleep = no_sleep;
        avr_load_firmware(avr, &fw);
    }
    fflush(stdout);
    dup2(saved_stdout, STDOUT_FILENO);
    close(saved_stdout);
    if (loaded != 0) {
        fprintf(stderr, "simboard: cannot read %s\n", argv[optind]);
        return 1;
    }
    if (!avr) { fputs("simboard: simavr has no atmega328p\n", stderr); return 1; }

    /* the UART: bytes to the pty, not simavr's console; and no host sleep when the
     * firmware polls the UART's status (simavr's default), which would stall simulated time */
    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            on_uart_byte, NULL);

    int slave;
    char name[256];
    if (openpty(&pty_master, &slave, name, NULL, NULL) < 0) { perror("simboard: openpty"); return 1; }
    struct termios tio;
    tcgetattr(slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(slave, TCSANOW, &tio);
    fcntl(pty_master, F_SETFL, fcntl(pty_master, F_GETFL) | O_NONBLOCK);
    /* the slave stays open here too, so the master never sees EIO while no studio has it */
    if (link_arg) {
        char tmp[4096 + 8];
        snprintf(link_path, sizeof link_path, "%s", link_arg);
        snprintf(tmp, sizeof tmp, "%s.new", link_arg);
        unlink(tmp);
        if (symlink(name, tmp) < 0 || rename(tmp, link_arg) < 0) {
            perror("simboard: symlink");
            return 1;
        }
    }
    printf("pty %s\n", name);

    /* D2 and D3 are also INT0 and INT1, whose reset sense is "low level": held low by an
     * idle receiver, simavr re-polls them every cycle (strict mode) although the sketch
     * never enables them; one trigger per low edge is the same for a disabled interrupt */
    avr_extint_set_strict_lvl_trig(avr, 0, 0);
    avr_extint_set_strict_lvl_trig(avr, 1, 0);
    for (int ch = 0; ch < N_CH; ch++)
        pin_irq[ch] = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), FIRST_PIN + ch);
    /* the first frame 50 ms in, after the sketch's setup() */
    avr_cycle_timer_register(avr, 50000u * CYCLES_PER_US, on_frame, NULL);

    struct sigaction sa;
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGINT, &sa, NULL);
    signal(SIGPIPE, SIG_IGN);
    fcntl(STDIN_FILENO, F_SETFL, fcntl(STDIN_FILENO, F_GETFL) | O_NONBLOCK);

    int stdin_open = 1, rc = 0;
    wall0 = mono_s();
    while (!stopping) {
        const avr_cycle_count_t target = avr->cycle + SLICE_CYCLES;
        while (avr->cycle < target) {
            const int state = avr_run(avr);
            if (state == cpu_Done || state == cpu_Crashed) {
                fprintf(stderr, "simboard: the firmware stopped (state %d)\n", state);
                stopping = 1, rc = 1;
                break;
            }
        }
        /* pacing: simulated time never runs ahead of the wall clock */
        const double ahead = (double)avr->cycle / F_CPU - (mono_s() - wall0);
        if (-ahead > behind_max_s) behind_max_s = -ahead;
        struct pollfd pfd = {STDIN_FILENO, POLLIN, 0};
        struct timespec ts = {0, 0};
        if (ahead > 0) ts.tv_sec = (time_t)ahead, ts.tv_nsec = (long)((ahead - (double)ts.tv_sec) * 1e9);
        const int ready = ppoll(&pfd, stdin_open ? 1 : 0, &ts, NULL);
        if (ready > 0 && read_commands(&stdin_open)) break;
        if (ready > 0 && ahead > 0) {  /* woken early by a command: sleep out the rest */
            const double rest = (double)avr->cycle / F_CPU - (mono_s() - wall0);
            if (rest > 0) {
                ts.tv_sec = (time_t)rest, ts.tv_nsec = (long)((rest - (double)ts.tv_sec) * 1e9);
                nanosleep(&ts, NULL);
            }
        }
    }
    if (link_path[0]) unlink(link_path);
    close(slave);
    close(pty_master);
    return rc;
}
