import { chromium } from 'playwright-core';
const b = await chromium.launch({ executablePath: '/usr/bin/chromium', headless: true, args: ['--headless=new','--no-sandbox','--enable-unsafe-webgpu','--enable-features=Vulkan','--use-angle=swiftshader','--use-vulkan=swiftshader'] });
const p = await b.newPage({ viewport: { width: 256, height: 192 } });
p.on('console', (m) => console.log('console:', m.text().slice(0, 600)));
await p.goto(`http://127.0.0.1:8777/scenes/viewer-ref#cam=0.15,0.1,0.4,6,-3,60&ui=0`);
await p.waitForFunction(() => window.strata?.viewer);
console.log(await p.evaluate(async () => { const v = window.strata.viewer; await v.loaded; await v.frame(); return v.state(); }));
await b.close();
