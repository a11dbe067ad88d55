// What browser and GPU a viewer bench actually ran on, read from the page at run time (never written in):
// the browser's own version, its user agent, the WebGPU adapter's info and the WebGL2 renderer string.
export async function browserEnvironment(browser, page) {
  const page_ = await page.evaluate(async () => {
    const adapter = await navigator.gpu?.requestAdapter?.().catch(() => null);
    const info = adapter?.info ?? {};
    const gl = document.createElement('canvas').getContext('webgl2');
    const ext = gl?.getExtension('WEBGL_debug_renderer_info');
    return {
      user_agent: navigator.userAgent,
      webgpu_adapter: adapter ? { vendor: info.vendor ?? '', architecture: info.architecture ?? '', device: info.device ?? '', description: info.description ?? '' } : null,
      webgl2_renderer: gl ? String(gl.getParameter(ext ? ext.UNMASKED_RENDERER_WEBGL : gl.RENDERER)) : null,
    };
  });
  return { browser: browser.version(), ...page_ };
}
