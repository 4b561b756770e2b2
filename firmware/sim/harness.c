/*
 * simavr test harness for the wheatnav motor-controller firmware.
 *
 *   harness FIRMWARE.elf [--realtime F] [--plant] [--baud N] [--link PATH]
 *
 * Runs the ATmega328P firmware in libsimavr and connects:
 *   - UART0 <-> a pseudo-terminal (its path is the first line on the control channel),
 *     fed one byte per UART frame time of simulated time, so a host driver (pyserial)
 *     talks to the firmware as to a real Arduino;
 *   - the e-stop input (PD2) and, with --plant, a steering plant model: the DC steering
 *     motor output (OC1A duty + PB4 direction) turns a simulated wheel whose angle is
 *     fed back as potentiometer millivolts on ADC0;
 *   - a control channel on stdin/stdout (one command per line, see handle_command()):
 *     sampled outputs (PWM duty from the timer registers, direction pins), reset count
 *     and the simulated cycle count, so tests measure in simulated time.
 *
 * The simulated clock is paced to at most F x real time (default 1.0), so a host that
 * sends heartbeats on the wall clock is never slower, in simulated time, than it is on
 * a real chip.  All output changes are time-stamped in simulated cycles.
 *
 * The UART pty part of simavr (parts/uart_pty) is not used: its stop can hang in
 * pthread_join, and its thread feeds bytes as fast as the fifo takes them; this harness
 * is single-threaded and feeds bytes at the line rate.
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_adc.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"

/* ATmega328P data-space addresses of the registers the harness samples */
#define R_PINB 0x23
#define R_DDRB 0x24
#define R_PORTB 0x25
#define R_PIND 0x29
#define R_DDRD 0x2A
#define R_PORTD 0x2B
#define R_TCCR0A 0x44
#define R_TCCR0B 0x45
#define R_OCR0A 0x47
#define R_OCR0B 0x48
#define R_TCCR1A 0x80
#define R_TCCR1B 0x81
#define R_ICR1L 0x86
#define R_ICR1H 0x87
#define R_OCR1AL 0x88
#define R_OCR1AH 0x89

#define SAMPLE_CYCLES 1600 /* 100 us at 16 MHz */
#define QUEUE_SIZE (1 << 16)

typedef struct {
    uint8_t buf[QUEUE_SIZE];
    size_t head, len;
} queue_t;

static int q_push(queue_t *q, uint8_t b)
{
    if (q->len == QUEUE_SIZE)
        return 0;
    q->buf[(q->head + q->len) % QUEUE_SIZE] = b;
    q->len++;
    return 1;
}

static int q_pop(queue_t *q, uint8_t *b)
{
    if (!q->len)
        return 0;
    *b = q->buf[q->head];
    q->head = (q->head + 1) % QUEUE_SIZE;
    q->len--;
    return 1;
}

/* sampled outputs */
typedef struct {
    double lduty, rduty, steer_duty, steer_us;
    int ldir, rdir, steer_dir, cutter, led, lout, rout;
} outputs_t;

enum { EV_LDUTY, EV_LDIR, EV_RDUTY, EV_RDIR, EV_STEER_DUTY, EV_STEER_US, EV_STEER_DIR, EV_CUTTER, EV_COUNT };
static const char *ev_names[EV_COUNT] = {"lduty", "ldir", "rduty", "rdir", "steer_duty", "steer_us", "steer_dir", "cutter"};

typedef struct {
    avr_cycle_count_t cycle;
    int name; /* EV_* or -1 for reset */
    double value;
} event_t;

#define MAX_EVENTS 200000
static event_t *events;
static size_t n_events, events_lost;

static avr_t *avr;
static FILE *ctl;
static queue_t rx_q, tx_q;
static int pty_master = -1, pty_slave = -1;
static char pty_name[128];
static int xon = 1, plugged = 1, plant = 0, estop_level = 0;
static avr_irq_t *uart_in_irq, *adc0_irq;
static avr_cycle_count_t byte_cycles, last_rx_cycle;
static unsigned long long rx_bytes, tx_bytes, rx_dropped, tx_dropped;
static unsigned resets;
static int crashed;
static void (*core_reset)(avr_t *);
static outputs_t last_out;
static double plant_angle_deg, plant_rate_dps = 60.0, plant_mv_per_deg = 50.0, plant_stiction = 0.1;
static int pot_mv = 2500;

/* Pin-level measurement of the PWM outputs, independent of the register decoding above:
 * high time accumulated from the pin's level changes over 10 ms windows. */
#define PIN_WINDOW_CYCLES 160000
typedef struct {
    int level;
    avr_cycle_count_t since, high;
    double duty; /* high fraction over the last complete window */
} pin_meter_t;
/* OC0A PD6 left, OC0B PD5 right. (simavr 1.6 does not drive OC1A in fast PWM mode 14, so
 * the steering output is decoded from the timer-1 registers only.) */
static pin_meter_t meters[2];
static avr_cycle_count_t window_start;

static void pin_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    pin_meter_t *m = param;
    int level = value ? 1 : 0;
    if (level == m->level)
        return;
    if (m->level)
        m->high += avr->cycle - m->since;
    m->level = level;
    m->since = avr->cycle;
}

static void pin_window(void)
{
    avr_cycle_count_t now = avr->cycle, span = now - window_start;
    if (span < PIN_WINDOW_CYCLES)
        return;
    for (int i = 0; i < 2; i++) {
        pin_meter_t *m = &meters[i];
        if (m->level) {
            m->high += now - m->since;
            m->since = now;
        }
        m->duty = (double)m->high / span;
        m->high = 0;
    }
    window_start = now;
}

static void record(int name, double value)
{
    if (n_events >= MAX_EVENTS) {
        events_lost++;
        return;
    }
    events[n_events].cycle = avr->cycle;
    events[n_events].name = name;
    events[n_events].value = value;
    n_events++;
}

static int bit(int reg, int b) { return (avr->data[reg] >> b) & 1; }

/* Level or duty of an OCnx pin: the timer drives it when COMnx1 is set and the clock runs;
 * otherwise the PORT bit decides; an input pin floats and reads as 0 (board pull-downs). */
static double t0_duty(int com1_bit, int ocr, int port_bit)
{
    if (!bit(R_DDRD, port_bit))
        return 0.0;
    if (bit(R_TCCR0A, com1_bit) && (avr->data[R_TCCR0B] & 7))
        return (avr->data[ocr] + 1) / 256.0;
    return bit(R_PORTD, port_bit);
}

static void t1_output(double *duty, double *high_us)
{
    static const int presc[8] = {0, 1, 8, 64, 256, 1024, 0, 0};
    int cs = avr->data[R_TCCR1B] & 7;
    unsigned top = avr->data[R_ICR1L] | (avr->data[R_ICR1H] << 8);
    unsigned ocr = avr->data[R_OCR1AL] | (avr->data[R_OCR1AH] << 8);
    *duty = 0.0;
    *high_us = 0.0;
    if (!bit(R_DDRB, 1))
        return;
    if (bit(R_TCCR1A, 7) && presc[cs] && top) {
        if (ocr > top)
            ocr = top;
        *duty = (ocr + 1.0) / (top + 1.0);
        *high_us = (ocr + 1.0) * presc[cs] * 1e6 / avr->frequency;
    } else if (bit(R_PORTB, 1)) {
        *duty = 1.0;
    }
}

static outputs_t sample(void)
{
    outputs_t o;
    o.lduty = t0_duty(7, R_OCR0A, 6); /* OC0A = PD6 */
    o.rduty = t0_duty(5, R_OCR0B, 5); /* OC0B = PD5 */
    o.ldir = bit(R_DDRD, 7) && bit(R_PORTD, 7);
    o.rdir = bit(R_DDRB, 0) && bit(R_PORTB, 0);
    t1_output(&o.steer_duty, &o.steer_us);
    o.steer_dir = bit(R_DDRB, 4) && bit(R_PORTB, 4);
    o.cutter = bit(R_DDRD, 4) && bit(R_PORTD, 4);
    o.led = bit(R_DDRB, 5) && bit(R_PORTB, 5);
    return o;
}

static void compare(int name, double old, double now)
{
    if (old != now)
        record(name, now);
}

/* The e-stop switch is modelled at the PIND read: the port's pull-up logic (and its reset)
 * cannot override it, as a real normally-closed switch to GND would not be overridden. */
static avr_io_read_t port_pind_read;
static void *port_pind_param;

static uint8_t pind_read(avr_t *a, avr_io_addr_t addr, void *param)
{
    (void)param;
    uint8_t v = port_pind_read ? port_pind_read(a, addr, port_pind_param) : a->data[addr];
    v = estop_level ? (v | 0x04) : (v & ~0x04);
    a->data[addr] = v;
    return v;
}

static void set_pot_mv(int mv)
{
    if (mv < 0)
        mv = 0;
    if (mv > 5000)
        mv = 5000;
    pot_mv = mv;
    avr_raise_irq(adc0_irq, (uint32_t)mv);
}

static void sample_and_record(void)
{
    outputs_t o = sample();
    compare(EV_LDUTY, last_out.lduty, o.lduty);
    compare(EV_LDIR, last_out.ldir, o.ldir);
    compare(EV_RDUTY, last_out.rduty, o.rduty);
    compare(EV_RDIR, last_out.rdir, o.rdir);
    compare(EV_STEER_DUTY, last_out.steer_duty, o.steer_duty);
    compare(EV_STEER_US, last_out.steer_us, o.steer_us);
    compare(EV_STEER_DIR, last_out.steer_dir, o.steer_dir);
    compare(EV_CUTTER, last_out.cutter, o.cutter);
    last_out = o;
}

static avr_cycle_count_t sample_timer(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)a;
    (void)param;
    sample_and_record();
    pin_window();
    if (plant) {
        /* integrating steering actuator with stiction and end stops */
        double u = last_out.steer_dir ? -last_out.steer_duty : last_out.steer_duty;
        if (u > -plant_stiction && u < plant_stiction)
            u = 0;
        plant_angle_deg += plant_rate_dps * u * SAMPLE_CYCLES / avr->frequency;
        if (plant_angle_deg > 40)
            plant_angle_deg = 40;
        if (plant_angle_deg < -40)
            plant_angle_deg = -40;
        int mv = (int)(2500.0 + plant_angle_deg * plant_mv_per_deg + 0.5);
        if (mv != pot_mv)
            set_pot_mv(mv);
    }
    return when + SAMPLE_CYCLES;
}

static avr_cycle_count_t feed_timer(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)param;
    uint8_t b;
    if (!plugged) {
        while (q_pop(&rx_q, &b))
            rx_dropped++;
    } else if (xon && q_pop(&rx_q, &b)) {
        avr_raise_irq(uart_in_irq, b);
        rx_bytes++;
        last_rx_cycle = a->cycle;
    }
    return when + byte_cycles;
}

static void uart_out_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    tx_bytes++;
    if (!plugged)
        return; /* cable cut: the host hears nothing either */
    if (!q_push(&tx_q, (uint8_t)value)) {
        /* nobody reads the pty: keep the newest bytes */
        uint8_t dummy;
        q_pop(&tx_q, &dummy);
        q_push(&tx_q, (uint8_t)value);
    }
}

static void xon_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    (void)param;
    xon = 1;
}

static void xoff_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    (void)param;
    xon = 0;
}

static void start_timers(void)
{
    avr_cycle_timer_cancel(avr, sample_timer, NULL);
    avr_cycle_timer_cancel(avr, feed_timer, NULL);
    avr_cycle_timer_register(avr, SAMPLE_CYCLES, sample_timer, NULL);
    avr_cycle_timer_register(avr, byte_cycles, feed_timer, NULL);
}

/* every reset after the power-on one (watchdog, or a jump through the reset vector) */
static void reset_hook(avr_t *a)
{
    if (core_reset)
        core_reset(a);
    resets++;
    record(-1, resets);
    sample_and_record(); /* the pins fall back to inputs right now */
}

static void print_status(void)
{
    outputs_t o = sample();
    fprintf(ctl,
            "status cycle=%llu freq=%u resets=%u crashed=%d lduty=%.6f ldir=%d rduty=%.6f rdir=%d "
            "steer_duty=%.6f steer_us=%.3f steer_dir=%d cutter=%d led=%d estop=%d pot_mv=%d "
            "angle=%.3f rx_bytes=%llu rx_dropped=%llu last_rx_cycle=%llu tx_bytes=%llu plugged=%d "
            "pc=%u events_lost=%zu lduty_pin=%.4f rduty_pin=%.4f tx_dropped=%llu\n",
            (unsigned long long)avr->cycle, avr->frequency, resets, crashed, o.lduty, o.ldir, o.rduty,
            o.rdir, o.steer_duty, o.steer_us, o.steer_dir, o.cutter, o.led, estop_level, pot_mv,
            plant_angle_deg, rx_bytes, rx_dropped, (unsigned long long)last_rx_cycle, tx_bytes,
            plugged, (unsigned)avr->pc, events_lost, meters[0].duty, meters[1].duty, tx_dropped);
}

static int hexval(int c)
{
    if (c >= '0' && c <= '9')
        return c - '0';
    if (c >= 'a' && c <= 'f')
        return c - 'a' + 10;
    if (c >= 'A' && c <= 'F')
        return c - 'A' + 10;
    return -1;
}

/* Control commands (one per line; each answers one line, "events" answers lines + "end"):
 *   status                 snapshot of outputs, counters and the cycle count
 *   events                 output changes since the last call: "ev CYCLE NAME VALUE"
 *   estop 0|1              e-stop input released / pressed (pin HIGH = pressed)
 *   unplug | plug          cut / restore the cable, both directions (bytes are dropped)
 *   inject HEX             queue bytes for the UART as if received on the line
 *   pot MV                 potentiometer millivolts (turns the plant model off)
 *   plant 0|1 [ANGLE]      steering plant model off/on, optional start angle (deg)
 *   jump ADDR              set the program counter (byte address): simulate a lock-up
 *   quit
 */
static int handle_command(char *line)
{
    char cmd[32] = {0};
    char arg[4096] = {0};
    sscanf(line, "%31s %4095[^\n]", cmd, arg);
    if (!strcmp(cmd, "status")) {
        print_status();
    } else if (!strcmp(cmd, "events")) {
        for (size_t i = 0; i < n_events; i++)
            fprintf(ctl, "ev %llu %s %.6f\n", (unsigned long long)events[i].cycle,
                    events[i].name < 0 ? "reset" : ev_names[events[i].name], events[i].value);
        n_events = 0;
        fprintf(ctl, "end\n");
    } else if (!strcmp(cmd, "estop")) {
        estop_level = atoi(arg) ? 1 : 0;
        fprintf(ctl, "ok cycle=%llu\n", (unsigned long long)avr->cycle);
    } else if (!strcmp(cmd, "unplug") || !strcmp(cmd, "plug")) {
        plugged = !strcmp(cmd, "plug");
        fprintf(ctl, "ok cycle=%llu\n", (unsigned long long)avr->cycle);
    } else if (!strcmp(cmd, "inject")) {
        size_t n = 0;
        for (char *p = arg; p[0] && p[1]; p += 2) {
            int hi = hexval(p[0]), lo = hexval(p[1]);
            if (hi < 0 || lo < 0)
                break;
            n += q_push(&rx_q, (uint8_t)(hi << 4 | lo));
        }
        fprintf(ctl, "ok queued=%zu cycle=%llu\n", n, (unsigned long long)avr->cycle);
    } else if (!strcmp(cmd, "pot")) {
        plant = 0;
        set_pot_mv(atoi(arg));
        fprintf(ctl, "ok\n");
    } else if (!strcmp(cmd, "plant")) {
        double angle = 0;
        int on = 0;
        int n = sscanf(arg, "%d %lf", &on, &angle);
        plant = on;
        if (n == 2)
            plant_angle_deg = angle;
        fprintf(ctl, "ok\n");
    } else if (!strcmp(cmd, "jump")) {
        avr->pc = (avr_flashaddr_t)strtoul(arg, NULL, 0);
        fprintf(ctl, "ok cycle=%llu\n", (unsigned long long)avr->cycle);
    } else if (!strcmp(cmd, "quit")) {
        fprintf(ctl, "bye\n");
        fflush(ctl);
        return 1;
    } else {
        fprintf(ctl, "error unknown command '%s'\n", cmd);
    }
    fflush(ctl);
    return 0;
}

static uint64_t wall_us(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000u + ts.tv_nsec / 1000;
}

static void die(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "harness: ");
    vfprintf(stderr, fmt, ap);
    fprintf(stderr, "\n");
    va_end(ap);
    exit(2);
}

int main(int argc, char **argv)
{
    const char *elf = NULL, *link = NULL;
    double realtime = 1.0;
    unsigned baud = 115200;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--realtime") && i + 1 < argc)
            realtime = atof(argv[++i]);
        else if (!strcmp(argv[i], "--plant"))
            plant = 1;
        else if (!strcmp(argv[i], "--baud") && i + 1 < argc)
            baud = (unsigned)atoi(argv[++i]);
        else if (!strcmp(argv[i], "--link") && i + 1 < argc)
            link = argv[++i];
        else if (argv[i][0] != '-' && !elf)
            elf = argv[i];
        else
            die("usage: harness FIRMWARE.elf [--realtime F] [--plant] [--baud N] [--link PATH]");
    }
    if (!elf)
        die("usage: harness FIRMWARE.elf [--realtime F] [--plant] [--baud N] [--link PATH]");
    signal(SIGPIPE, SIG_IGN);

    /* simavr logs with printf: keep stdout for the control channel only */
    int ctl_fd = dup(1);
    dup2(2, 1);
    ctl = fdopen(ctl_fd, "w");
    events = calloc(MAX_EVENTS, sizeof(event_t));

    elf_firmware_t fw;
    memset(&fw, 0, sizeof(fw));
    if (elf_read_firmware(elf, &fw) != 0)
        die("cannot read firmware '%s'", elf);
    if (!fw.mmcu[0])
        die("'%s' has no .mmcu section (build with avr_mcu_section.h)", elf);
    avr = avr_make_mcu_by_name(fw.mmcu);
    if (!avr)
        die("unknown mcu '%s'", fw.mmcu);
    avr_init(avr);
    avr_load_firmware(avr, &fw);
    if (!avr->frequency)
        avr->frequency = 16000000;
    avr->vcc = avr->avcc = avr->aref = 5000;
    avr->log = 0;
    /* simavr's UART takes 11 bit times per byte (it always counts a parity bit): feeding
     * faster would queue bytes in its fifo and blur the arrival time of each byte */
    byte_cycles = (avr_cycle_count_t)((double)avr->frequency * 11.0 / baud + 0.5);

    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    uart_in_irq = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_out_hook, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON),
                            xon_hook, NULL);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF),
                            xoff_hook, NULL);
    /* chain in front of the ioport's own PIND read handler (simavr allows one per address) */
    port_pind_read = avr->io[AVR_DATA_TO_IO(R_PIND)].r.c;
    port_pind_param = avr->io[AVR_DATA_TO_IO(R_PIND)].r.param;
    avr->io[AVR_DATA_TO_IO(R_PIND)].r.c = pind_read;
    avr->io[AVR_DATA_TO_IO(R_PIND)].r.param = NULL;
    adc0_irq = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0);
    set_pot_mv(2500);

    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 6), pin_hook, &meters[0]);
    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 5), pin_hook, &meters[1]);

    core_reset = avr->reset;
    avr->reset = reset_hook;
    last_out = sample();
    start_timers();

    struct termios tio;
    if (openpty(&pty_master, &pty_slave, pty_name, NULL, NULL) != 0)
        die("openpty: %s", strerror(errno));
    tcgetattr(pty_slave, &tio);
    cfmakeraw(&tio);
    tcsetattr(pty_slave, TCSANOW, &tio);
    fcntl(pty_master, F_SETFL, fcntl(pty_master, F_GETFL) | O_NONBLOCK);
    if (link) {
        unlink(link);
        if (symlink(pty_name, link) != 0)
            die("symlink %s: %s", link, strerror(errno));
    }
    fcntl(0, F_SETFL, fcntl(0, F_GETFL) | O_NONBLOCK);
    fprintf(ctl, "pty %s freq=%u\n", pty_name, avr->frequency);
    fflush(ctl);

    const avr_cycle_count_t slice = avr->frequency / 1000; /* 1 ms of simulated time */
    uint64_t t0 = wall_us();
    avr_cycle_count_t c0 = avr->cycle;
    char line[16384];
    size_t line_len = 0;
    int quit = 0;
    while (!quit) {
        if (!crashed) {
            avr_cycle_count_t target = avr->cycle + slice;
            while (avr->cycle < target) {
                int st = avr_run(avr);
                if (st == cpu_Done || st == cpu_Crashed) {
                    crashed = 1;
                    break;
                }
            }
        } else {
            usleep(1000);
        }
        /* a reset clears simavr's cycle timers: re-arm sampling and UART feeding */
        if (!crashed && !avr_cycle_timer_status(avr, sample_timer, NULL))
            start_timers();
        /* host -> firmware; stop reading while our queue is full (back-pressure) */
        uint8_t buf[4096];
        while (rx_q.len + sizeof(buf) <= QUEUE_SIZE) {
            ssize_t n = read(pty_master, buf, sizeof(buf));
            if (n <= 0)
                break;
            for (ssize_t i = 0; i < n; i++)
                q_push(&rx_q, buf[i]);
        }
        /* firmware -> host; a real TX line does not wait for a listener: what the pty
         * cannot take is lost (so a late client never gets a backlog of stale telemetry) */
        while (tx_q.len) {
            size_t chunk = tx_q.len;
            if (tx_q.head + chunk > QUEUE_SIZE)
                chunk = QUEUE_SIZE - tx_q.head;
            ssize_t n = write(pty_master, tx_q.buf + tx_q.head, chunk);
            if (n <= 0) {
                tx_dropped += tx_q.len;
                tx_q.head = tx_q.len = 0;
                break;
            }
            tx_q.head = (tx_q.head + (size_t)n) % QUEUE_SIZE;
            tx_q.len -= (size_t)n;
        }
        /* control channel */
        for (;;) {
            ssize_t n = read(0, line + line_len, sizeof(line) - 1 - line_len);
            if (n == 0) {
                quit = 1; /* the test runner went away */
                break;
            }
            if (n < 0)
                break;
            line_len += (size_t)n;
            char *nl;
            while (!quit && (nl = memchr(line, '\n', line_len))) {
                *nl = 0;
                quit = handle_command(line);
                size_t used = (size_t)(nl - line) + 1;
                memmove(line, line + used, line_len - used);
                line_len -= used;
            }
            if (line_len >= sizeof(line) - 1)
                line_len = 0; /* overlong line: drop it */
        }
        /* pacing: simulated time never runs ahead of realtime x wall time */
        if (realtime > 0 && !crashed) {
            double sim_us = (double)(avr->cycle - c0) * 1e6 / avr->frequency;
            double wall = (double)(wall_us() - t0) * realtime;
            if (sim_us > wall + 200)
                usleep((useconds_t)((sim_us - wall) / realtime));
        }
    }
    if (link)
        unlink(link);
    return 0;
}
