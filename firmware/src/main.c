/*
 * wheatnav motor controller firmware for the ATmega328P (Arduino Uno / Nano, 16 MHz).
 *
 * Drives the front steering (hobby servo, or DC motor + potentiometer under position
 * control; chosen at build time with -DSTEER_DC=0/1), two rear drive motors through
 * PWM + direction H-bridges and a cutter-bar relay, and watches an emergency-stop input.
 * The host talks the framed protocol of protocol.h / docs/motor-protocol.md.
 *
 * Pins (Arduino names):
 *   D2  PD2  e-stop input: normally-closed switch to GND, internal pull-up;
 *            HIGH (pressed or wire broken) = emergency stop
 *   D4  PD4  cutter relay (HIGH = cutter on)
 *   D5  PD5  OC0B right rear PWM         D6  PD6  OC0A left rear PWM (7.8 kHz)
 *   D7  PD7  left rear direction (HIGH = reverse)
 *   D8  PB0  right rear direction (HIGH = reverse)
 *   D9  PB1  OC1A steering: servo pulse (50 Hz) or DC motor PWM (20 kHz)
 *   D12 PB4  steering DC motor direction (HIGH = towards negative = right)
 *   D13 PB5  status LED
 *   A0  PC0  steering potentiometer (DC build)
 *
 * Safety: all outputs are driven low before anything else (boards need pull-downs on the
 * PWM inputs for the ~70 ms the pins float during reset); a DRIVE command is obeyed for
 * COMMAND_TIMEOUT_MS only; the e-stop latches until MSG_ESTOP_RESET with the input released;
 * the hardware watchdog resets a stuck loop into that same safe state.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <stdint.h>
#include <string.h>
#include <util/atomic.h>
#include <util/crc16.h>

#include "avr_mcu_section.h"
#include "protocol.h"

#ifndef F_CPU
#error "F_CPU must be defined"
#endif

/* ---- build-time configuration (override with -D on the make command line) ---- */
#ifndef STEER_DC
#define STEER_DC 0 /* 0: hobby servo on D9, 1: DC motor + pot on A0 */
#endif
#ifndef FW_VERSION_MAJOR
#define FW_VERSION_MAJOR 1
#endif
#ifndef FW_VERSION_MINOR
#define FW_VERSION_MINOR 0
#endif
#ifndef FW_VERSION_PATCH
#define FW_VERSION_PATCH 0
#endif
#ifndef BAUD
#define BAUD 115200UL
#endif
#ifndef COMMAND_TIMEOUT_MS
#define COMMAND_TIMEOUT_MS 250 /* no valid DRIVE for this long -> motors stop */
#endif
#ifndef TELEMETRY_PERIOD_MS
#define TELEMETRY_PERIOD_MS 100
#endif
#ifndef MAX_SPEED_MMPS
#define MAX_SPEED_MMPS 1000 /* speed that gives full PWM (open loop) */
#endif
#ifndef STEER_MAX_CDEG
#define STEER_MAX_CDEG 3000 /* steering command limit, centidegrees */
#endif
#ifndef DRIVE_RAMP_PER_MS
#define DRIVE_RAMP_PER_MS 2 /* PWM steps per ms when accelerating (0..255 in 128 ms) */
#endif
#ifndef SERVO_CENTER_US
#define SERVO_CENTER_US 1500
#endif
#ifndef SERVO_US_PER_DEG
#define SERVO_US_PER_DEG 15 /* +left -> longer pulse; negate to reverse */
#endif
#ifndef POT_CENTER_ADC
#define POT_CENTER_ADC 512 /* ADC counts at straight ahead */
#endif
#ifndef POT_ADC_PER_DEG_X100
#define POT_ADC_PER_DEG_X100 1023 /* 10.23 counts per degree, +left -> higher */
#endif
#ifndef POT_MIN_ADC
#define POT_MIN_ADC 20 /* below: wire broken / shorted -> fault */
#endif
#ifndef POT_MAX_ADC
#define POT_MAX_ADC 1003
#endif
#ifndef STEER_KP_PWM_PER_DEG
#define STEER_KP_PWM_PER_DEG 25
#endif
#ifndef STEER_DEADBAND_CDEG
#define STEER_DEADBAND_CDEG 50
#endif
#ifndef STEER_MIN_PWM
#define STEER_MIN_PWM 40 /* overcome static friction outside the deadband */
#endif
#ifndef STEER_STALL_CDEG
#define STEER_STALL_CDEG 300
#endif
#ifndef STEER_STALL_MS
#define STEER_STALL_MS 3000
#endif
#define PARSER_GAP_MS 10 /* a frame stalled this long mid-way is dropped */
#define STEER_PWM_TOP 799 /* timer1 TOP in DC mode: 16 MHz / 800 = 20 kHz */

/* simavr reads this section to know the chip; it is not part of the HEX. */
AVR_MCU(F_CPU, "atmega328p");
AVR_MCU_VOLTAGES(5000, 5000, 5000);

/* ---- reset cause, captured before the C runtime (WDT stays on after a WDT reset) ---- */
uint8_t reset_cause __attribute__((section(".noinit")));
void early_init(void) __attribute__((naked, used, section(".init3")));
void early_init(void)
{
    reset_cause = MCUSR;
    MCUSR = 0;
    wdt_disable();
}

/* ---- time ---- */
static volatile uint32_t ms_now_isr;

ISR(TIMER2_COMPA_vect) { ms_now_isr++; }

static uint32_t millis(void)
{
    uint32_t t;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { t = ms_now_isr; }
    return t;
}

/* ---- UART with interrupt-driven ring buffers ---- */
#define RX_SIZE 64 /* powers of two */
#define TX_SIZE 128
static volatile uint8_t rx_buf[RX_SIZE];
static volatile uint8_t rx_head, rx_tail;
static volatile uint8_t tx_buf[TX_SIZE];
static volatile uint8_t tx_head, tx_tail;

static struct {
    uint16_t frames_ok, crc_errors, bad_frames, rx_overruns, timeouts, seq_gaps;
} counters;
static volatile uint8_t rx_overruns_isr;

ISR(USART_RX_vect)
{
    uint8_t status = UCSR0A;
    uint8_t b = UDR0;
    if (status & (_BV(FE0) | _BV(DOR0))) {
        rx_overruns_isr++;
        return;
    }
    uint8_t next = (rx_head + 1) & (RX_SIZE - 1);
    if (next == rx_tail) {
        rx_overruns_isr++;
        return;
    }
    rx_buf[rx_head] = b;
    rx_head = next;
}

ISR(USART_UDRE_vect)
{
    if (tx_head == tx_tail) {
        UCSR0B &= ~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buf[tx_tail];
    tx_tail = (tx_tail + 1) & (TX_SIZE - 1);
}

static int rx_pop(uint8_t *b)
{
    if (rx_head == rx_tail)
        return 0;
    *b = rx_buf[rx_tail];
    rx_tail = (rx_tail + 1) & (RX_SIZE - 1);
    return 1;
}

static uint8_t tx_free(void)
{
    uint8_t used;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { used = (tx_head - tx_tail) & (TX_SIZE - 1); }
    return (TX_SIZE - 1) - used;
}

static void tx_put(uint8_t b)
{
    tx_buf[tx_head] = b;
    tx_head = (tx_head + 1) & (TX_SIZE - 1);
}

static uint8_t tx_seq;

/* Queue one frame; a frame that does not fit is dropped whole (telemetry is periodic). */
static void send_frame(uint8_t type, const uint8_t *payload, uint8_t len)
{
    if (tx_free() < (uint8_t)(len + 7))
        return;
    uint16_t crc = 0xFFFF;
    tx_put(PROTO_SYNC0);
    tx_put(PROTO_SYNC1);
    tx_put(len);
    crc = _crc_xmodem_update(crc, len);
    tx_put(tx_seq);
    crc = _crc_xmodem_update(crc, tx_seq);
    tx_seq++;
    tx_put(type);
    crc = _crc_xmodem_update(crc, type);
    for (uint8_t i = 0; i < len; i++) {
        tx_put(payload[i]);
        crc = _crc_xmodem_update(crc, payload[i]);
    }
    tx_put(crc & 0xFF);
    tx_put(crc >> 8);
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { UCSR0B |= _BV(UDRIE0); }
}

static void uart_init(void)
{
    const uint16_t ubrr = (uint16_t)((F_CPU + 4UL * BAUD) / (8UL * BAUD) - 1UL);
    UCSR0A = _BV(U2X0); /* before UBRR: simavr derives its byte time when UBRR0L is written */
    UBRR0H = ubrr >> 8;
    UBRR0L = ubrr & 0xFF;
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

/* ---- outputs ---- */
static int16_t pwm_left, pwm_right; /* applied, signed -255..255 */
static int16_t pwm_steer;           /* DC: signed duty -255..255; servo: pulse us or 0 */
static uint8_t cutter_on;

static void set_drive_left(int16_t v)
{
    pwm_left = v;
    if (v < 0) {
        PORTD |= _BV(PD7);
        v = -v;
    } else {
        PORTD &= ~_BV(PD7);
    }
    if (v == 0) {
        /* fast PWM with OCR=0 still gives a 1/256 spike: disconnect the pin instead */
        TCCR0A &= ~_BV(COM0A1);
        PORTD &= ~_BV(PD6);
    } else {
        OCR0A = (uint8_t)v;
        TCCR0A |= _BV(COM0A1);
    }
}

static void set_drive_right(int16_t v)
{
    pwm_right = v;
    if (v < 0) {
        PORTB |= _BV(PB0);
        v = -v;
    } else {
        PORTB &= ~_BV(PB0);
    }
    if (v == 0) {
        TCCR0A &= ~_BV(COM0B1);
        PORTD &= ~_BV(PD5);
    } else {
        OCR0B = (uint8_t)v;
        TCCR0A |= _BV(COM0B1);
    }
}

#if STEER_DC
static void set_steer_output(int16_t v)
{
    pwm_steer = v;
    if (v < 0) {
        PORTB |= _BV(PB4);
        v = -v;
    } else {
        PORTB &= ~_BV(PB4);
    }
    if (v == 0) {
        TCCR1A &= ~_BV(COM1A1);
        PORTB &= ~_BV(PB1);
    } else {
        OCR1A = (uint16_t)(((uint32_t)v * (STEER_PWM_TOP + 1UL)) / 256UL);
        TCCR1A |= _BV(COM1A1);
    }
}
#else
/* pulse_us == 0 stops the pulses (the servo goes limp, like every other motor) */
static void set_steer_output(int16_t pulse_us)
{
    pwm_steer = pulse_us;
    if (pulse_us <= 0) {
        TCCR1A &= ~_BV(COM1A1);
        PORTB &= ~_BV(PB1);
    } else {
        OCR1A = (uint16_t)(pulse_us * 2 - 1); /* 0.5 us ticks */
        TCCR1A |= _BV(COM1A1);
    }
}
#endif

static void outputs_off(void)
{
    set_drive_left(0);
    set_drive_right(0);
    set_steer_output(0);
    PORTD &= ~_BV(PD4);
    cutter_on = 0;
}

static void io_init(void)
{
    /* drive every output low first: safe state before timers are configured */
    PORTD = _BV(PD2); /* pull-up on the e-stop input, all outputs low */
    DDRD = _BV(PD4) | _BV(PD5) | _BV(PD6) | _BV(PD7);
    PORTB = 0;
    DDRB = _BV(PB0) | _BV(PB1) | _BV(PB4) | _BV(PB5);

    /* timer0: fast PWM, TOP 0xFF, /8 -> 7.8 kHz, pins disconnected until used */
    TCCR0A = _BV(WGM01) | _BV(WGM00);
    TCCR0B = _BV(CS01);
    /* timer1: fast PWM mode 14 (TOP = ICR1) */
    TCCR1A = _BV(WGM11);
#if STEER_DC
    ICR1 = STEER_PWM_TOP;
    TCCR1B = _BV(WGM13) | _BV(WGM12) | _BV(CS10); /* /1 -> 20 kHz */
    ADMUX = _BV(REFS0);                            /* AVcc reference, ADC0 */
    ADCSRA = _BV(ADEN) | _BV(ADSC) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0); /* first conversion */
    DIDR0 = _BV(ADC0D);
#else
    ICR1 = 39999;                                  /* 20 ms at 0.5 us */
    TCCR1B = _BV(WGM13) | _BV(WGM12) | _BV(CS11); /* /8 */
#endif
    /* timer2: CTC 1 kHz system tick */
    TCCR2A = _BV(WGM21);
    OCR2A = (uint8_t)(F_CPU / 64UL / 1000UL - 1UL);
    TCCR2B = _BV(CS22);
    TIMSK2 = _BV(OCIE2A);
    outputs_off();
}

/* ---- controller state ---- */
static uint8_t state = STATE_STOPPED;
static uint8_t tflags;
static uint8_t last_ack_seq;
static uint8_t have_rx_seq, last_rx_seq;
static uint32_t last_drive_ms;
static int16_t steer_target_cdeg, steer_meas_cdeg;
static int16_t drive_target; /* signed PWM the rear motors ramp to */
static uint16_t pot_adc;
static uint32_t stall_since_ms;

static uint8_t estop_input(void) { return (PIND & _BV(PD2)) != 0; }

static void enter_estop(uint8_t software)
{
    state = STATE_ESTOP;
    if (software)
        tflags |= TFLAG_SW_ESTOP;
    drive_target = 0;
    outputs_off();
}

#if STEER_DC
static void enter_fault(uint8_t flag)
{
    if (state == STATE_ESTOP)
        return;
    state = STATE_FAULT;
    tflags |= flag;
    drive_target = 0;
    outputs_off();
}
#endif

static void enter_stopped(void)
{
    if (state == STATE_RUNNING)
        state = STATE_STOPPED;
    drive_target = 0;
    outputs_off();
}

static int16_t clamp16(int32_t v, int16_t lo, int16_t hi)
{
    return v < lo ? lo : (v > hi ? hi : (int16_t)v);
}

static void put16(uint8_t *p, uint16_t v)
{
    p[0] = v & 0xFF;
    p[1] = v >> 8;
}

static int16_t get16(const uint8_t *p) { return (int16_t)(p[0] | ((uint16_t)p[1] << 8)); }

static void send_telemetry(void)
{
    uint8_t p[32];
    uint8_t f = tflags;
    if (estop_input())
        f |= TFLAG_ESTOP_INPUT;
    if (cutter_on)
        f |= TFLAG_CUTTER;
#if STEER_DC
    f |= TFLAG_STEER_DC;
#endif
    p[0] = last_ack_seq;
    p[1] = state;
    p[2] = f;
    p[3] = reset_cause;
    put16(p + 4, (uint16_t)steer_target_cdeg);
    put16(p + 6, (uint16_t)steer_meas_cdeg);
    put16(p + 8, (uint16_t)pwm_left);
    put16(p + 10, (uint16_t)pwm_right);
    put16(p + 12, (uint16_t)pwm_steer);
    uint32_t t = millis();
    put16(p + 14, (uint16_t)t);
    put16(p + 16, (uint16_t)(t >> 16));
    put16(p + 18, counters.frames_ok);
    put16(p + 20, counters.crc_errors);
    put16(p + 22, counters.bad_frames);
    put16(p + 24, counters.rx_overruns);
    put16(p + 26, counters.timeouts);
    put16(p + 28, counters.seq_gaps);
    put16(p + 30, pot_adc);
    send_frame(MSG_TELEMETRY, p, 32);
}

static void send_pong(void)
{
    uint8_t p[14] = {'W', 'N', 'M', 'C', PROTO_VERSION, FW_VERSION_MAJOR, FW_VERSION_MINOR,
                     FW_VERSION_PATCH, STEER_DC ? STEER_MODE_DC : STEER_MODE_SERVO};
    put16(p + 9, MAX_SPEED_MMPS);
    put16(p + 11, STEER_MAX_CDEG);
    p[13] = COMMAND_TIMEOUT_MS / 10;
    send_frame(MSG_PONG, p, 14);
}

static void send_nack(uint8_t seq, uint8_t type, uint8_t reason)
{
    uint8_t p[3] = {seq, type, reason};
    send_frame(MSG_NACK, p, 3);
}

static void handle_frame(uint8_t seq, uint8_t type, const uint8_t *payload, uint8_t len)
{
    static const uint8_t expected_len[] = {0, 0, 5, 0, 0, 0, 0}; /* by type 0..6 */
    if (type < MSG_PING || type > MSG_GET_STATUS) {
        counters.bad_frames++;
        send_nack(seq, type, NACK_UNKNOWN_TYPE);
        return;
    }
    if (len != expected_len[type]) {
        counters.bad_frames++;
        send_nack(seq, type, NACK_BAD_LENGTH);
        return;
    }
    counters.frames_ok++;
    if (have_rx_seq && seq != (uint8_t)(last_rx_seq + 1))
        counters.seq_gaps++;
    have_rx_seq = 1;
    last_rx_seq = seq;
    last_ack_seq = seq;

    switch (type) {
    case MSG_PING:
        send_pong();
        return;
    case MSG_DRIVE:
        if (state == STATE_STOPPED || state == STATE_RUNNING) {
            int16_t steer = clamp16(get16(payload), -STEER_MAX_CDEG, STEER_MAX_CDEG);
            int32_t pwm = (int32_t)get16(payload + 2) * 255 / MAX_SPEED_MMPS;
            state = STATE_RUNNING;
            tflags &= ~TFLAG_TIMEOUT;
            last_drive_ms = millis();
            steer_target_cdeg = steer;
            drive_target = clamp16(pwm, -255, 255);
            cutter_on = (payload[4] & DRIVE_FLAG_CUTTER) != 0;
            if (cutter_on)
                PORTD |= _BV(PD4);
            else
                PORTD &= ~_BV(PD4);
#if !STEER_DC
            set_steer_output(SERVO_CENTER_US + (int16_t)((int32_t)steer * SERVO_US_PER_DEG / 100));
            steer_meas_cdeg = steer; /* no feedback from a hobby servo: report the command */
#endif
        }
        break;
    case MSG_STOP:
        enter_stopped();
        break;
    case MSG_ESTOP:
        enter_estop(1);
        break;
    case MSG_ESTOP_RESET:
        if (state == STATE_ESTOP || state == STATE_FAULT) {
            if (estop_input()) {
                send_nack(seq, type, NACK_ESTOP_ACTIVE); /* the NACK is the answer */
                return;
            }
            state = STATE_STOPPED;
            tflags &= ~(TFLAG_SW_ESTOP | TFLAG_POT_FAULT | TFLAG_STALL_FAULT);
            stall_since_ms = millis();
        }
        break;
    case MSG_GET_STATUS:
        break;
    }
    send_telemetry();
}

/* ---- frame parser: byte-wise state machine, drops and counts bad frames ----
 * The bytes of the frame in progress are kept from its sync on; when the frame turns out
 * bad, the bytes after its first sync byte are scanned again, so a good frame that began
 * inside a corrupt one (noise that looked like a header) is not lost. */
enum { P_SYNC0, P_SYNC1, P_LEN, P_SEQ, P_TYPE, P_PAYLOAD, P_CRC0, P_CRC1 };
#define FRAME_MAX (PROTO_MAX_PAYLOAD + 7)
static struct {
    uint8_t st, len;
    uint16_t crc;
    uint8_t raw[FRAME_MAX]; /* SYNC0 SYNC1 LEN SEQ TYPE PAYLOAD... CRC */
    uint8_t raw_len;
    uint32_t last_byte_ms;
} parser;

/* Returns 1 when the frame in progress was rejected and its bytes need a rescan. */
static uint8_t parse_byte(uint8_t b)
{
    if (parser.st == P_SYNC0) {
        if (b == PROTO_SYNC0) {
            parser.raw[0] = b;
            parser.raw_len = 1;
            parser.st = P_SYNC1;
        }
        return 0;
    }
    if (parser.st == P_SYNC1) {
        if (b == PROTO_SYNC1) {
            parser.raw[parser.raw_len++] = b;
            parser.st = P_LEN;
        } else if (b != PROTO_SYNC0) {
            parser.st = P_SYNC0;
        } /* else: A5 A5 - the second one may start the frame; raw[0] is already A5 */
        return 0;
    }
    parser.raw[parser.raw_len++] = b;
    switch (parser.st) {
    case P_LEN:
        if (b > PROTO_MAX_PAYLOAD) {
            counters.bad_frames++;
            parser.st = P_SYNC0;
            return 1;
        }
        parser.len = b;
        parser.crc = _crc_xmodem_update(0xFFFF, b);
        parser.st = P_SEQ;
        break;
    case P_SEQ:
        parser.crc = _crc_xmodem_update(parser.crc, b);
        parser.st = P_TYPE;
        break;
    case P_TYPE:
        parser.crc = _crc_xmodem_update(parser.crc, b);
        parser.st = parser.len ? P_PAYLOAD : P_CRC0;
        break;
    case P_PAYLOAD:
        parser.crc = _crc_xmodem_update(parser.crc, b);
        if (parser.raw_len >= 5 + parser.len)
            parser.st = P_CRC0;
        break;
    case P_CRC0:
        parser.st = P_CRC1;
        break;
    case P_CRC1:
        parser.st = P_SYNC0;
        if ((parser.raw[parser.raw_len - 2] | ((uint16_t)b << 8)) == parser.crc) {
            handle_frame(parser.raw[3], parser.raw[4], parser.raw + 5, parser.len);
            return 0;
        }
        counters.crc_errors++;
        return 1;
    }
    return 0;
}

/* Feed bytes (copied first: src may be parser.raw itself). */
static void parse_input(const uint8_t *src, uint8_t count)
{
    /* live bytes never exceed one frame in progress + the new byte: each rescan drops one */
    uint8_t work[FRAME_MAX + 1];
    uint8_t n = count, i = 0;
    memcpy(work, src, count);
    while (i < n) {
        if (parse_byte(work[i++])) {
            uint8_t rest = n - i, m = parser.raw_len - 1;
            memmove(work + m, work + i, rest);
            memcpy(work, parser.raw + 1, m);
            n = m + rest;
            i = 0;
        }
    }
}

/* ---- periodic work, once per millisecond ---- */
#if STEER_DC
static void steering_control(uint32_t now)
{
    /* the conversion started one tick ago is long done (104 us at /128; 200 us for the
     * first); until it is, ADC reads 0, which must not look like a broken wire */
    static uint8_t adc_valid;
    if (!(ADCSRA & _BV(ADSC))) {
        pot_adc = ADC;
        adc_valid = 1;
        ADCSRA |= _BV(ADSC);
    }
    if (!adc_valid)
        return;
    steer_meas_cdeg = (int16_t)(((int32_t)pot_adc - POT_CENTER_ADC) * 10000L / POT_ADC_PER_DEG_X100);
    if (pot_adc < POT_MIN_ADC || pot_adc > POT_MAX_ADC) {
        if (state != STATE_ESTOP && state != STATE_FAULT)
            enter_fault(TFLAG_POT_FAULT);
        return;
    }
    if (state != STATE_RUNNING) {
        stall_since_ms = now;
        return;
    }
    int16_t err = steer_target_cdeg - steer_meas_cdeg;
    int16_t mag = err < 0 ? -err : err;
    if (mag <= STEER_STALL_CDEG)
        stall_since_ms = now;
    else if (now - stall_since_ms > STEER_STALL_MS) {
        enter_fault(TFLAG_STALL_FAULT);
        return;
    }
    int16_t out = 0;
    if (mag > STEER_DEADBAND_CDEG) {
        int32_t u = (int32_t)mag * STEER_KP_PWM_PER_DEG / 100;
        if (u < STEER_MIN_PWM)
            u = STEER_MIN_PWM;
        if (u > 255)
            u = 255;
        out = err < 0 ? -(int16_t)u : (int16_t)u;
    }
    set_steer_output(out);
}
#endif

static void drive_ramp(void)
{
    int16_t cur = pwm_left, tgt = drive_target;
    /* pass through zero, so a reversal never flips the direction pin under PWM */
    if ((cur > 0 && tgt < 0) || (cur < 0 && tgt > 0))
        tgt = 0;
    if (tgt > cur + DRIVE_RAMP_PER_MS)
        tgt = cur + DRIVE_RAMP_PER_MS;
    else if (tgt < cur - DRIVE_RAMP_PER_MS)
        tgt = cur - DRIVE_RAMP_PER_MS;
    if (tgt != cur) {
        set_drive_left(tgt);
        set_drive_right(tgt);
    }
}

static void tick(uint32_t now)
{
    if (estop_input() && state != STATE_ESTOP)
        enter_estop(0);
    /* last_drive_ms is the tick the frame arrived in, up to 1 ms late: compare with one tick
     * less so the motors are off at most COMMAND_TIMEOUT_MS after the frame, never later */
    if (state == STATE_RUNNING && now - last_drive_ms >= COMMAND_TIMEOUT_MS - 1) {
        counters.timeouts++;
        tflags |= TFLAG_TIMEOUT;
        enter_stopped();
    }
    /* (a lone sync byte waiting for its partner is not a frame yet: no count, no timeout) */
    if (parser.st > P_SYNC1 && now - parser.last_byte_ms > PARSER_GAP_MS) {
        /* a frame stalled half-way: drop it, but look for a frame start inside it */
        counters.bad_frames++;
        parser.st = P_SYNC0;
        if (parser.raw_len > 1)
            parse_input(parser.raw + 1, parser.raw_len - 1);
    }
#if STEER_DC
    steering_control(now);
#endif
    if (state == STATE_RUNNING)
        drive_ramp();
    /* LED: on when running, 2 Hz blink in e-stop / fault, off when stopped */
    if (state == STATE_RUNNING || ((state == STATE_ESTOP || state == STATE_FAULT) && (now & 256)))
        PORTB |= _BV(PB5);
    else
        PORTB &= ~_BV(PB5);
}

int main(void)
{
    io_init();
    uart_init();
    /* 60 ms: the loop below runs every few microseconds; a stuck loop resets into io_init() */
    wdt_enable(WDTO_60MS);
    sei();

    uint32_t last_tick = millis();
    uint32_t last_telemetry = last_tick;
    send_telemetry(); /* announce the boot (reset cause) */
    for (;;) {
        wdt_reset();
        uint8_t b;
        uint32_t now = millis();
        uint8_t ov;
        ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
        {
            ov = rx_overruns_isr;
            rx_overruns_isr = 0;
        }
        counters.rx_overruns += ov;
        while (rx_pop(&b)) {
            parser.last_byte_ms = now;
            parse_input(&b, 1);
        }
        if (now != last_tick) {
            last_tick = now;
            tick(now);
        }
        if (now - last_telemetry >= TELEMETRY_PERIOD_MS) {
            last_telemetry = now;
            send_telemetry();
        }
    }
}
